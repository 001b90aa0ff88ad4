// NRRD and 3D Slicer segmentation reading (teem) against an independent Python reader
// (tests/segmentation/nrrd_peer.py: header parsed by hand, numpy, gzip, bz2), on files the peer
// writes and on the real .seg.nrrd files 3D Slicer wrote.
#include <gtest/gtest.h>

#include <malloc.h>
#include <sys/stat.h>

#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "peer_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/nrrd_io.hpp"
#include "error_message.hpp"
#include "test_paths.hpp"

namespace prostasim::segmentation {
namespace {
namespace fs = std::filesystem;
using testing::quoted;
using testing::shared_real_dir;
using Json = nlohmann::json;

fs::path nrrd_peer_script() {
  return prostasim::testing::source_dir() / "tests/segmentation/nrrd_peer.py";
}

std::string run_nrrd_peer(const std::string& arguments) {
  return testing::run_command(std::string(testing::system_python()) + " " +
                              quoted(nrrd_peer_script()) + " " + arguments);
}

Json describe(const fs::path& file) { return Json::parse(run_nrrd_peer("describe " + quoted(file)))[0]; }

void expect_affine_near(const Eigen::Matrix4d& ours, const Json& theirs, double tolerance,
                        const std::string& what) {
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      EXPECT_NEAR(ours(r, c), theirs[r][c].get<double>(), tolerance)
          << what << " voxel-to-world entry (" << r << "," << c << ")";
}

using testing::input_error_message;

std::vector<std::int32_t> read_int32(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::size_t>(in.tellg());
  in.seekg(0);
  std::vector<std::int32_t> values(size / sizeof(std::int32_t));
  in.read(reinterpret_cast<char*>(values.data()), static_cast<std::streamsize>(size));
  return values;
}

// The world box (min and max over the voxel centres) of a geometry, RAS mm.
std::pair<Eigen::Vector3d, Eigen::Vector3d> world_box(const segmentation::ImageGeometry& g) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d p = g.world_point(c & 1 ? g.dims[0] - 1 : 0, c & 2 ? g.dims[1] - 1 : 0,
                                            c & 4 ? g.dims[2] - 1 : 0);
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return {lo, hi};
}

class NrrdPeerFiles : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scratch_ = std::make_unique<testing::ScratchDir>("nrrd_io");
    run_nrrd_peer("make " + quoted(scratch_->path() / "peer"));
    std::ifstream in(scratch_->path() / "peer/manifest.json");
    manifest_ = Json::parse(in);
  }
  static void TearDownTestSuite() { scratch_.reset(); }
  static fs::path file(const std::string& name) { return scratch_->path() / "peer" / name; }
  static inline std::unique_ptr<testing::ScratchDir> scratch_;
  static inline Json manifest_;
};

TEST_F(NrrdPeerFiles, EveryEncodingSpaceAndTypeGivesThePeersFrameAndVoxels) {
  ASSERT_GE(manifest_["good"].size(), 10u);
  for (const auto& [name, expected] : manifest_["good"].items()) {
    SCOPED_TRACE(name);
    const segmentation::LabelImage image = segmentation::read_nrrd_label_image(file(name));
    EXPECT_EQ(image.geometry.dims[0], expected["dims"][0].get<std::int64_t>());
    EXPECT_EQ(image.geometry.dims[1], expected["dims"][1].get<std::int64_t>());
    EXPECT_EQ(image.geometry.dims[2], expected["dims"][2].get<std::int64_t>());
    expect_affine_near(image.geometry.voxel_to_world, expected["voxel_to_world"], 1e-9, name);
    const std::vector<std::int32_t> truth = read_int32(expected["voxels"].get<std::string>());
    ASSERT_EQ(image.voxels.size(), truth.size());
    EXPECT_EQ(image.voxels, truth);
    // The peer reads its own file the same way (its frame is what it wrote).
    expect_affine_near(image.geometry.voxel_to_world, expected["peer"]["voxel_to_world"], 1e-9,
                       name + " (peer)");
  }
}

TEST_F(NrrdPeerFiles, AnLpsPointIsTheRasPointWithXAndYNegated) {
  // lps_raw.nrrd and ras_gzip.nrrd describe one volume in the two conventions.
  const segmentation::LabelImage lps = segmentation::read_nrrd_label_image(file("lps_raw.nrrd"));
  const segmentation::LabelImage ras = segmentation::read_nrrd_label_image(file("ras_gzip.nrrd"));
  const segmentation::NrrdHeaderInfo header = segmentation::read_nrrd_header(file("lps_raw.nrrd"));
  EXPECT_EQ(header.space, "left-posterior-superior");
  // The header says origin (40, -12.5, 7) in LPS: RAS (-40, 12.5, 7).
  EXPECT_NEAR(lps.geometry.world_point(0, 0, 0).x(), -40.0, 1e-12);
  EXPECT_NEAR(lps.geometry.world_point(0, 0, 0).y(), 12.5, 1e-12);
  EXPECT_NEAR(lps.geometry.world_point(0, 0, 0).z(), 7.0, 1e-12);
  EXPECT_TRUE(lps.geometry.voxel_to_world.isApprox(ras.geometry.voxel_to_world, 1e-12));
}

TEST_F(NrrdPeerFiles, BrokenFilesAreRefusedNamingTheFileAndTheProblem) {
  ASSERT_GE(manifest_["bad"].size(), 20u);
  for (const auto& [name, expected_word] : manifest_["bad"].items()) {
    if (name.find(".seg.nrrd") != std::string::npos) continue;  // segmentation faults: below
    SCOPED_TRACE(name);
    const std::string message = input_error_message([&] { segmentation::read_nrrd_label_image(file(name)); });
    EXPECT_NE(message.find(file(name).string()), std::string::npos) << message;
    EXPECT_NE(message.find(expected_word.get<std::string>()), std::string::npos) << message;
  }
  EXPECT_NE(input_error_message([&] { segmentation::read_nrrd_label_image(file("no_such.nrrd")); }).find("not found"),
            std::string::npos);
  EXPECT_NE(input_error_message([&] { segmentation::read_nrrd_label_image(scratch_->path()); }).find("regular file"),
            std::string::npos);
}

TEST_F(NrrdPeerFiles, MutatedFilesAreReadOrRefusedNeverCrash) {
  // Deterministic mutations of a plain and a layered file: truncations, header bytes replaced,
  // payload bytes replaced. Each must read or throw InputError (teem aborts on some inputs
  // unless guarded; a crash ends this test program).
  std::uint32_t state = 12345;
  const auto next = [&] { return state = state * 1664525u + 1013904223u; };
  int refused = 0, read = 0;
  for (const std::string name : {"lps_raw.nrrd", "layered.seg.nrrd", "las_bzip2.nrrd"}) {
    std::ifstream in(file(name), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t header_end = bytes.find("\n\n");
    ASSERT_NE(header_end, std::string::npos);
    for (int trial = 0; trial < 150; ++trial) {
      std::string mutated = bytes;
      if (trial % 3 == 0) {
        mutated.resize(next() % (header_end + 40));
      } else if (trial % 3 == 1) {
        for (int m = 0; m < 3; ++m) mutated[next() % (header_end + 2)] = "0123456789 :()-,.\nabcxyz"[next() % 24];
      } else {
        for (int m = 0; m < 8; ++m) mutated[header_end + 2 + next() % (mutated.size() - header_end - 2)] = static_cast<char>(next());
      }
      const fs::path path = scratch_->path() / ("mutated_" + name);
      {
        std::ofstream out(path, std::ios::binary);
        out << mutated;
      }
      try {
        if (name.find(".seg.") != std::string::npos) {
          segmentation::read_slicer_segmentation(path);
        } else {
          segmentation::read_nrrd_label_image(path);
        }
        ++read;
      } catch (const pipeline::InputError& e) {
        ++refused;
        EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
      }
    }
  }
  EXPECT_GT(refused, 200);
  EXPECT_GT(read, 10);  // payload changes in raw files still read
}

TEST_F(NrrdPeerFiles, DetachedDataMustBeRegularFilesListedOneByOne) {
  // A detached header names the files teem opens for the voxels: a device or FIFO would block or
  // never end, a pattern expands to any number of names. Each is refused naming the header.
  const fs::path dir = scratch_->path() / "detached";
  fs::create_directories(dir);
  const auto header = [&](const std::string& name, const std::string& data_file) {
    const fs::path path = dir / name;
    std::ofstream out(path, std::ios::binary);
    out << "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nspace: left-posterior-superior\n"
           "space directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (0,0,0)\nencoding: raw\n"
           "data file: " << data_file << "\n";
    return path;
  };
  const fs::path fifo = dir / "voxels.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::vector<std::pair<fs::path, std::string>> cases = {
      {header("device.nhdr", "/dev/zero"), "/dev/zero is not a regular file"},
      {header("fifo.nhdr", "voxels.fifo"), "voxels.fifo is not a regular file"},
      {header("pattern.nhdr", "slice%03d.raw 1 100000 1"), "file-name pattern"},
      {header("missing.nhdr", "nowhere.raw"), "nowhere.raw does not exist"},
  };
  for (const auto& [path, expected] : cases) {
    SCOPED_TRACE(path.filename().string());
    const std::string message = input_error_message([&] { segmentation::read_nrrd_label_image(path); });
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    EXPECT_NE(message.find(expected), std::string::npos) << message;
  }
  // A regular data file beside the header, named relative to it, reads.
  {
    std::ofstream raw(dir / "voxels.raw", std::ios::binary);
    raw << std::string("\x01\x02\x03\x04\x05\x06\x07\x08", 8);
  }
  const segmentation::LabelImage labels = segmentation::read_nrrd_label_image(header("good.nhdr", "voxels.raw"));
  ASSERT_EQ(labels.voxels.size(), 8u);
  EXPECT_EQ(labels.voxels[7], 8);
}

TEST_F(NrrdPeerFiles, TheMemoryCapIsCheckedBeforeAnyVoxelIsRead) {
  segmentation::NrrdReadLimits tiny;
  tiny.max_voxels = 100;  // lps_raw.nrrd has 120
  const std::string message = input_error_message([&] { segmentation::read_nrrd_label_image(file("lps_raw.nrrd"), tiny); });
  EXPECT_NE(message.find("memory cap"), std::string::npos) << message;
  // The 64e9-voxel header is refused from its header alone (no allocation attempted).
  EXPECT_NE(input_error_message([&] { segmentation::read_nrrd_header(file("huge_sizes.nrrd")); }).find("memory cap"),
            std::string::npos);
}

TEST_F(NrrdPeerFiles, RefusedCompressedPayloadsLeaveNoMemoryBehind) {
  // teem 1.12's readers returned from their error paths without closing the stream: 3.7 MB lost
  // per read of each bzip2 file here (a level-9 stream's decoder, whatever the file's size), 56 KB
  // per gzip file. Memory in use by this process (heap and mmapped blocks, glibc's count) must
  // not grow over 20 reads of each. (Under AddressSanitizer glibc's count stays flat; LeakSanitizer
  // checks instead.)
  const auto in_use = [] {
    const struct mallinfo2 m = mallinfo2();
    return static_cast<double>(m.uordblks + m.hblkhd);
  };
  const std::vector<std::string> names = {"truncated_bzip2.nrrd", "damaged_bzip2.nrrd",
                                          "short_bzip2.nrrd",     "skip_past_end_bzip2.nrrd",
                                          "truncated_gzip.nrrd",  "damaged_gzip.nrrd"};
  for (const std::string& name : names) input_error_message([&] { segmentation::read_nrrd_label_image(file(name)); });
  const double before = in_use();
  for (int round = 0; round < 20; ++round) {
    for (const std::string& name : names) {
      EXPECT_NE(input_error_message([&] { segmentation::read_nrrd_label_image(file(name)); }).find("voxel data"),
                std::string::npos);
    }
  }
  EXPECT_LT(in_use() - before, 1e6) << "bytes still in use after 120 refused reads";
}

TEST_F(NrrdPeerFiles, LayeredSegmentationsFlattenWithTheLaterSegmentWinning) {
  for (const std::string name : {"layered.seg.nrrd", "single_layer.seg.nrrd", "segmentation_named_plain.nrrd"}) {
    SCOPED_TRACE(name);
    const Json& peer = manifest_["segmentations"][name];
    const segmentation::SlicerSegmentation seg = segmentation::read_slicer_segmentation(file(name));
    expect_affine_near(seg.labels.geometry.voxel_to_world, peer["voxel_to_world"], 1e-9, name);
    ASSERT_EQ(seg.segments.size(), peer["segments"].size());
    for (std::size_t s = 0; s < seg.segments.size(); ++s) {
      const Json& theirs = peer["segments"][s];
      EXPECT_EQ(seg.segments[s].name, theirs["name"].get<std::string>());
      EXPECT_EQ(seg.segments[s].layer, theirs["layer"].get<int>());
      EXPECT_EQ(seg.segments[s].label_value, theirs["label_value"].get<int>());
      EXPECT_EQ(seg.segments[s].voxel_count, theirs["voxel_count"].get<std::int64_t>());
      EXPECT_EQ(seg.segments[s].flattened_label, static_cast<int>(s) + 1);
      const std::int64_t kept = std::count(seg.labels.voxels.begin(), seg.labels.voxels.end(),
                                           seg.segments[s].flattened_label);
      EXPECT_EQ(kept, peer["flattened_voxel_count"][std::to_string(s + 1)].get<std::int64_t>());
      EXPECT_EQ(kept + seg.segments[s].voxels_overridden, seg.segments[s].voxel_count);
    }
    EXPECT_EQ(seg.overlap_voxel_count, peer["overlap_voxel_count"].get<std::int64_t>());
  }
  // The layered file overlaps by construction (the sphere crosses both layer-0 segments).
  const segmentation::SlicerSegmentation layered = segmentation::read_slicer_segmentation(file("layered.seg.nrrd"));
  EXPECT_GT(layered.overlap_voxel_count, 0);
  EXPECT_EQ(layered.header.layer_count, 3);
  EXPECT_TRUE(layered.header.is_slicer_segmentation);
  EXPECT_FALSE(segmentation::read_nrrd_header(file("lps_raw.nrrd")).is_slicer_segmentation);
  // The header-only list agrees with the full read (counts aside).
  const std::vector<segmentation::SlicerSegment> listed = segmentation::read_slicer_segment_list(file("layered.seg.nrrd"));
  ASSERT_EQ(listed.size(), layered.segments.size());
  for (std::size_t s = 0; s < listed.size(); ++s) {
    EXPECT_EQ(listed[s].name, layered.segments[s].name);
    EXPECT_EQ(listed[s].flattened_label, layered.segments[s].flattened_label);
  }
}

TEST_F(NrrdPeerFiles, FilesFromBeforeSharedLayersKeepOneSegmentPerLayer) {
  const segmentation::SlicerSegmentation seg = segmentation::read_slicer_segmentation(file("old_format.seg.nrrd"));
  ASSERT_EQ(seg.segments.size(), 3u);
  for (std::size_t s = 0; s < 3; ++s) {
    EXPECT_EQ(seg.segments[s].layer, static_cast<int>(s));
    EXPECT_EQ(seg.segments[s].label_value, 1);
    EXPECT_EQ(seg.segments[s].voxel_count, manifest_["old_format"]["voxel_count"][s].get<std::int64_t>());
  }
}

TEST_F(NrrdPeerFiles, InconsistentSegmentationsAreRefused) {
  int checked = 0;
  for (const auto& [name, expected_word] : manifest_["bad"].items()) {
    if (name.find(".seg.nrrd") == std::string::npos) continue;
    SCOPED_TRACE(name);
    const std::string message = input_error_message([&] { segmentation::read_slicer_segmentation(file(name)); });
    EXPECT_NE(message.find(file(name).string()), std::string::npos) << message;
    EXPECT_NE(message.find(expected_word.get<std::string>()), std::string::npos) << message;
    ++checked;
  }
  EXPECT_GE(checked, 6);
  // A plain 4-D file is not a label map.
  EXPECT_NE(input_error_message([&] { segmentation::read_nrrd_label_image(file("layered.seg.nrrd")); }).find("layers"),
            std::string::npos);
}

class SlicerRealFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(shared_real_dir() / "slicer/Segmentation.seg.nrrd")) {
      GTEST_SKIP() << "shared real data not found at " << shared_real_dir();
    }
  }
};

TEST_F(SlicerRealFiles, SegmentVoxelCountsAndWorldBoxMatchThePeerAndSlicersOwnGeometry) {
  for (const std::string name : {"Segmentation.seg.nrrd", "SegmentationOverlapping.seg.nrrd"}) {
    SCOPED_TRACE(name);
    const fs::path path = shared_real_dir() / "slicer" / name;
    const Json peer = describe(path);
    const segmentation::SlicerSegmentation seg = segmentation::read_slicer_segmentation(path);
    EXPECT_EQ(seg.header.space, "left-posterior-superior");
    ASSERT_EQ(seg.segments.size(), peer["segments"].size());
    std::int64_t labelled = 0;
    for (std::size_t s = 0; s < seg.segments.size(); ++s) {
      EXPECT_EQ(seg.segments[s].name, peer["segments"][s]["name"].get<std::string>());
      EXPECT_EQ(seg.segments[s].voxel_count, peer["segments"][s]["voxel_count"].get<std::int64_t>());
      EXPECT_GT(seg.segments[s].voxel_count, 0);
      const std::int64_t kept = std::count(seg.labels.voxels.begin(), seg.labels.voxels.end(),
                                           seg.segments[s].flattened_label);
      EXPECT_EQ(kept, peer["flattened_voxel_count"][std::to_string(s + 1)].get<std::int64_t>());
      labelled += kept;
    }
    EXPECT_EQ(labelled, std::count_if(seg.labels.voxels.begin(), seg.labels.voxels.end(),
                                      [](std::int32_t v) { return v != 0; }));
    EXPECT_EQ(seg.overlap_voxel_count, peer["overlap_voxel_count"].get<std::int64_t>());
    // World box of the voxel centres to 0.5 mm (in fact to round-off).
    const auto [lo, hi] = world_box(seg.labels.geometry);
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(lo[a], peer["world_box_min_mm"][a].get<double>(), 0.5);
      EXPECT_NEAR(hi[a], peer["world_box_max_mm"][a].get<double>(), 0.5);
    }
    // Slicer wrote its RAS ijk-to-RAS matrix into the header ("Reference image geometry"); with
    // extent offset 0 it is the stored grid's frame.
    ASSERT_TRUE(peer.contains("slicer_reference_ijk_to_ras"));
    for (int a = 0; a < 3; ++a) EXPECT_EQ(peer["slicer_reference_extent_offset"][a].get<int>(), 0);
    expect_affine_near(seg.labels.geometry.voxel_to_world, peer["slicer_reference_ijk_to_ras"], 1e-4,
                       name + " (Slicer's own RAS geometry)");
    // Anatomy as a check of the handedness: the right lung lies at larger RAS x than the left.
    const auto centroid_x = [&](const std::string& segment) {
      for (const Json& s : peer["segments"])
        if (s["name"] == segment) return s["centroid_mm"][0].get<double>();
      ADD_FAILURE() << "no segment " << segment;
      return 0.0;
    };
    EXPECT_GT(centroid_x("right lung"), centroid_x("left lung") + 100.0);
    double right_x = 0;
    std::int64_t right_n = 0;
    const int right_label = seg.segments[4].flattened_label;
    ASSERT_EQ(seg.segments[4].name, "right lung");
    const auto& g = seg.labels.geometry;
    for (std::int64_t k = 0; k < g.dims[2]; ++k)
      for (std::int64_t j = 0; j < g.dims[1]; ++j)
        for (std::int64_t i = 0; i < g.dims[0]; ++i)
          if (seg.labels.at(i, j, k) == right_label) {
            right_x += g.world_point(i, j, k).x();
            ++right_n;
          }
    if (name == "Segmentation.seg.nrrd") {  // no overlap: our centroid is the peer's
      EXPECT_NEAR(right_x / right_n, centroid_x("right lung"), 1e-6);
    }
  }
}

TEST_F(SlicerRealFiles, TheOverlappingFileHasTwoLayersAndTheSphereWins) {
  const segmentation::SlicerSegmentation seg =
      segmentation::read_slicer_segmentation(shared_real_dir() / "slicer/SegmentationOverlapping.seg.nrrd");
  EXPECT_EQ(seg.header.layer_count, 2);
  ASSERT_EQ(seg.segments.size(), 8u);
  EXPECT_EQ(seg.segments[7].name, "overlapping sphere");
  EXPECT_EQ(seg.segments[7].layer, 1);
  EXPECT_EQ(seg.segments[7].voxels_overridden, 0);  // listed last: it wins every overlap
  EXPECT_GT(seg.overlap_voxel_count, 0);
  std::int64_t overridden = 0;
  for (const segmentation::SlicerSegment& s : seg.segments) overridden += s.voxels_overridden;
  EXPECT_EQ(overridden, seg.overlap_voxel_count);  // two layers: each overlap costs one segment
}

}  // namespace
}  // namespace prostasim::segmentation
