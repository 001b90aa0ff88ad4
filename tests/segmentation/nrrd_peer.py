#!/usr/bin/python3
"""An independent NRRD reader and writer (Python, numpy, gzip, bz2; no teem) as the peer of
ProstaSim's teem-based NRRD and 3D Slicer segmentation reader.

  nrrd_peer.py describe FILE          JSON: sizes, RAS voxel-to-world, world box of the voxel
                                      centres, per segment (name, layer, label value, voxels),
                                      overlaps, flattened label counts (later segment wins) and
                                      the RAS geometry Slicer itself wrote into the header
  nrrd_peer.py make DIR               writes test files and DIR/manifest.json (good files with
                                      their expected frame and voxels; broken files with the
                                      word the refusal must contain)
  nrrd_peer.py dump FILE RAW          voxels of a plain NRRD as int32, x fastest, into RAW

Run with /usr/bin/python3 (Debian's numpy).
"""
import bz2
import gzip
import json
import os
import re
import sys

import numpy as np

TYPES = {
    "signed char": "i1", "int8": "i1", "int8_t": "i1", "char": "i1",
    "uchar": "u1", "unsigned char": "u1", "uint8": "u1", "uint8_t": "u1",
    "short": "i2", "short int": "i2", "signed short": "i2", "int16": "i2", "int16_t": "i2",
    "ushort": "u2", "unsigned short": "u2", "uint16": "u2", "uint16_t": "u2",
    "int": "i4", "signed int": "i4", "int32": "i4", "int32_t": "i4",
    "uint": "u4", "unsigned int": "u4", "uint32": "u4", "uint32_t": "u4",
    "longlong": "i8", "long long": "i8", "int64": "i8", "int64_t": "i8",
    "ulonglong": "u8", "unsigned long long": "u8", "uint64": "u8", "uint64_t": "u8",
    "float": "f4", "double": "f8",
}
# Sign of each world axis to turn the named space into RAS.
RAS_SIGN = {
    "right-anterior-superior": (1, 1, 1), "ras": (1, 1, 1),
    "left-posterior-superior": (-1, -1, 1), "lps": (-1, -1, 1),
    "left-anterior-superior": (-1, 1, 1), "las": (-1, 1, 1),
}


def parse_vector(text):
    text = text.strip()
    if text == "none":
        return None
    return [float(v) for v in text.strip("()").split(",")]


def read_header(path):
    raw = open(path, "rb").read()
    end = raw.find(b"\n\n")
    end = len(raw) if end < 0 else end  # a detached header may end the file without a blank line
    header = raw[:end].decode("latin-1").splitlines()
    fields, keys, listed = {}, {}, None
    assert header[0].startswith("NRRD000"), "not NRRD"
    for line in header[1:]:
        if listed is not None:  # after "data file: LIST" every line names a data file
            listed.append(line.strip())
            continue
        if line.startswith("#"):
            continue
        if ":=" in line:
            k, v = line.split(":=", 1)
            keys[k] = v
        else:
            k, v = line.split(":", 1)
            fields[k.strip()] = v.strip()
            if k.strip() == "data file" and v.strip() == "LIST":
                listed = []
    if listed is not None:
        fields["data file"] = listed
    return fields, keys, raw[end + 2:]


def decoded_payload(path, fields, payload):
    """The voxel bytes: each data file (or the attached payload) decompressed, then its first
    "byte skip" bytes dropped (NRRD counts them after decompression for gzip and bzip2)."""
    names = fields.get("data file", [])
    names = [names] if isinstance(names, str) else names
    pieces = [open(os.path.join(os.path.dirname(path), n), "rb").read() for n in names] or [payload]
    encoding = fields.get("encoding", "raw")
    skip = int(fields.get("byte skip", 0))
    decoded = []
    for piece in pieces:
        if encoding in ("gzip", "gz"):
            piece = gzip.decompress(piece)
        elif encoding in ("bzip2", "bz2"):
            piece = bz2.decompress(piece)
        decoded.append(piece[skip:])
    return b"".join(decoded)


def read_array(path):
    fields, keys, payload = read_header(path)
    payload = decoded_payload(path, fields, payload)
    sizes = [int(s) for s in fields["sizes"].split()]
    encoding = fields.get("encoding", "raw")
    dtype = np.dtype(TYPES[fields["type"]])
    if dtype.itemsize > 1:
        dtype = dtype.newbyteorder(">" if fields.get("endian", "little") == "big" else "<")
    if encoding in ("ascii", "text", "txt"):
        values = np.array(payload.decode().split(), dtype=np.float64).astype(dtype)
    else:
        values = np.frombuffer(payload, dtype=dtype, count=int(np.prod(sizes)))
    # NRRD stores the first axis fastest; numpy's C order wants it last.
    return fields, keys, values.reshape(sizes[::-1])


MM_PER_UNIT = {"mm": 1.0, "m": 1000.0, "um": 0.001}


def ras_affine(fields, spatial_axes):
    sign = np.array(RAS_SIGN.get(fields.get("space", "lps").lower(), (None,)), dtype=float)
    if "space units" in fields:
        units = re.findall(r'"([^"]*)"', fields["space units"])
        sign = sign * np.array([MM_PER_UNIT[u] for u in units])
    affine = np.eye(4)
    if "space directions" in fields:
        dirs = re.findall(r"\([^)]*\)|none", fields["space directions"])
        vectors = [parse_vector(d) for d in dirs]
        vectors = [vectors[a] for a in spatial_axes]
        for c in range(3):
            affine[:3, c] = sign * np.array(vectors[c])
        if "space origin" in fields:
            affine[:3, 3] = sign * np.array(parse_vector(fields["space origin"]))
    else:
        spacings = [float(s) for s in fields["spacings"].split()]
        for c in range(3):
            affine[c, c] = sign[c] * spacings[spatial_axes[c]]
        if "axis mins" in fields:
            mins = [float(s) for s in fields["axis mins"].split()]
            for c in range(3):
                # Cell-centred: the first sample sits half a spacing inside the min.
                affine[c, 3] = sign[c] * (mins[spatial_axes[c]] + spacings[spatial_axes[c]] / 2)
    return affine


def world_box(affine, dims):
    corners = np.array([[i, j, k, 1.0] for i in (0, dims[0] - 1) for j in (0, dims[1] - 1)
                        for k in (0, dims[2] - 1)])
    world = corners @ affine.T
    return world[:, :3].min(0).tolist(), world[:, :3].max(0).tolist()


def describe(path):
    fields, keys, array = read_array(path)
    dim = int(fields["dimension"])
    kinds = fields.get("kinds", " ".join(["domain"] * dim)).split()
    spatial = [a for a in range(dim) if kinds[a] in ("domain", "space", "???")]
    layer_axis = [a for a in range(dim) if a not in spatial]
    affine = ras_affine(fields, spatial)
    # array axes are reversed: NRRD axis a is numpy axis dim-1-a. Bring to (layer, k, j, i).
    if layer_axis:
        layers = np.moveaxis(array, dim - 1 - layer_axis[0], 0)
    else:
        layers = array[np.newaxis]
    dims = [int(fields["sizes"].split()[a]) for a in spatial]
    entry = {"file": path, "dims": dims, "layers": int(layers.shape[0]),
             "voxel_to_world": affine.tolist()}
    entry["world_box_min_mm"], entry["world_box_max_mm"] = world_box(affine, dims)
    segments = []
    n = 0
    while f"Segment{n}_ID" in keys or f"Segment{n}_Name" in keys:
        layer = int(keys.get(f"Segment{n}_Layer", 0))
        value = int(keys.get(f"Segment{n}_LabelValue", 1))
        mask = layers[layer] == value
        segments.append({"index": n, "name": keys.get(f"Segment{n}_Name", ""), "layer": layer,
                         "label_value": value, "voxel_count": int(mask.sum()), "mask": mask})
        n += 1
    if segments:
        membership = sum(s["mask"].astype(np.int32) for s in segments)
        entry["overlap_voxel_count"] = int((membership > 1).sum())
        flat = np.zeros(layers.shape[1:], dtype=np.int32)
        for s in segments:  # in file order: a later segment overwrites an earlier one
            flat[s["mask"]] = s["index"] + 1
        entry["flattened_voxel_count"] = {str(s["index"] + 1): int((flat == s["index"] + 1).sum())
                                          for s in segments}
        for s in segments:
            idx = np.argwhere(s["mask"])[:, ::-1]  # (i, j, k)
            world = np.c_[idx, np.ones(len(idx))] @ affine.T
            s["centroid_mm"] = world[:, :3].mean(0).tolist() if len(idx) else None
            del s["mask"]
        entry["segments"] = segments
    # What 3D Slicer wrote about the geometry, in its own RAS convention (ijk-to-RAS row-major).
    params = keys.get("Segmentation_ConversionParameters", "")
    match = re.search(r"Reference image geometry\|([^|]*)\|", params)
    if match:
        numbers = [float(v) for v in match.group(1).strip(";").split(";")]
        entry["slicer_reference_ijk_to_ras"] = np.array(numbers[:16]).reshape(4, 4).tolist()
        entry["slicer_reference_extent"] = [int(v) for v in numbers[16:22]]
        offset = keys.get("Segmentation_ReferenceImageExtentOffset", "0 0 0")
        entry["slicer_reference_extent_offset"] = [int(v) for v in offset.split()]
    return entry


def header_text(fields, keys=()):
    lines = ["NRRD0004"] + [f"{k}: {v}" for k, v in fields] + [f"{k}:={v}" for k, v in keys]
    return ("\n".join(lines) + "\n\n").encode()


def write(path, fields, payload, keys=()):
    with open(path, "wb") as f:
        f.write(header_text(fields, keys))
        f.write(payload)


def vec(v):
    return "(" + ",".join(repr(float(x)) for x in v) + ")"


def make(folder):
    os.makedirs(folder, exist_ok=True)
    manifest = {"good": {}, "bad": {}, "segmentations": {}}
    rng = np.random.default_rng(7)
    dims = (6, 5, 4)  # i, j, k
    labels = rng.integers(0, 5, size=dims[::-1]).astype(np.int16)  # numpy (k, j, i)
    # An oblique frame: a rotation about z by 20 degrees, then spacings 0.8, 1.1, 2.5.
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    directions = rotation @ np.diag([0.8, 1.1, 2.5])  # columns: steps of i, j, k (RAS)
    origin_ras = np.array([-40.0, 12.5, 7.0])
    ras = np.eye(4)
    ras[:3, :3] = directions
    ras[:3, 3] = origin_ras

    def good(name, fields, payload, expected_affine, values=labels, blank_line=True, **extra):
        with open(os.path.join(folder, name), "wb") as f:
            # Without the blank line when the header ends the file (after a LIST of data files).
            f.write((header_text(fields) if blank_line else header_text(fields)[:-1]) + payload)
        raw = os.path.join(folder, name + ".expected.raw")
        values.astype(np.int32).tofile(raw)
        manifest["good"][name] = {"voxel_to_world": expected_affine.tolist(), "dims": list(dims),
                                  "voxels": raw, "peer": describe(os.path.join(folder, name)),
                                  **extra}

    def spatial_fields(space, sign, type_name="short", encoding="raw", extra=()):
        d = [sign * directions[:, a] for a in range(3)]
        return [("type", type_name), ("dimension", "3"), ("space", space),
                ("sizes", " ".join(map(str, dims))),
                ("space directions", " ".join(vec(v) for v in d)),
                ("kinds", "domain domain domain"), ("endian", "little"),
                ("encoding", encoding), ("space origin", vec(sign * origin_ras)), *extra]

    lps = np.array([-1, -1, 1.0])
    las = np.array([-1, 1, 1.0])
    ras_sign = np.array([1, 1, 1.0])
    good("lps_raw.nrrd", spatial_fields("left-posterior-superior", lps), labels.astype("<i2").tobytes(), ras)
    good("ras_gzip.nrrd", spatial_fields("right-anterior-superior", ras_sign, encoding="gzip"),
         gzip.compress(labels.astype("<i2").tobytes()), ras)
    good("las_bzip2.nrrd", spatial_fields("left-anterior-superior", las, encoding="bzip2"),
         bz2.compress(labels.astype("<i2").tobytes()), ras)
    # bzip2 as teem reads it: "byte skip" counted in decoded bytes, big-endian values, a LIST of
    # data files each holding one stream.
    good("las_bzip2_byte_skip.nrrd",
         spatial_fields("left-anterior-superior", las, encoding="bzip2", extra=[("byte skip", "16")]),
         bz2.compress(b"16 bytes before." + labels.astype("<i2").tobytes()), ras)
    big_bzip2 = [(k, "big" if k == "endian" else "bzip2" if k == "encoding" else v)
                 for k, v in spatial_fields("RAS", ras_sign, "int")]
    good("ras_int32_big_endian_bzip2.nrrd", big_bzip2, bz2.compress(labels.astype(">i4").tobytes()), ras)
    # One file per slice (LIST's default piece is 2-D); the names run to the end of the header
    # file, which then has no blank line.
    names = [f"listed_{k}.raw.bz2" for k in range(dims[2])]
    for k, name in enumerate(names):
        with open(os.path.join(folder, name), "wb") as f:
            f.write(bz2.compress(labels[k].astype("<i2").tobytes()))
    listed = spatial_fields("LPS", lps, encoding="bzip2") + [("data file", "LIST\n" + "\n".join(names))]
    good("listed_bzip2.nhdr", listed, b"", ras, blank_line=False)
    good("lps_ascii.nrrd", spatial_fields("LPS", lps, encoding="ascii"),
         " ".join(str(int(v)) for v in labels.ravel()).encode() + b"\n", ras)
    big = [(k, "big" if k == "endian" else v) for k, v in spatial_fields("RAS", ras_sign, "int")]
    good("ras_int32_big_endian.nrrd", big, labels.astype(">i4").tobytes(), ras)
    good("lps_float_integral.nrrd", spatial_fields("LPS", lps, "float"), labels.astype("<f4").tobytes(), ras)
    good("lps_uint8.nrrd", spatial_fields("LPS", lps, "uchar"), labels.astype("u1").tobytes(), ras)
    # Metres are converted to mm.
    d_m = [lps * directions[:, a] / 1000 for a in range(3)]
    metres = [(k, " ".join(vec(v) for v in d_m) if k == "space directions" else
               vec(lps * origin_ras / 1000) if k == "space origin" else v)
              for k, v in spatial_fields("LPS", lps)]
    metres.append(("space units", '"m" "m" "m"'))
    good("lps_metres.nrrd", metres, labels.astype("<i2").tobytes(), ras)
    # A detached header with its data file beside it.
    with open(os.path.join(folder, "detached.raw.gz"), "wb") as f:
        f.write(gzip.compress(labels.astype("<i2").tobytes()))
    detached = spatial_fields("LPS", lps, encoding="gzip") + [("data file", "detached.raw.gz")]
    good("detached.nhdr", detached, b"", ras)
    # No space field: spacings and axis mins, LPS as ITK reads it.
    spacing = [0.8, 1.1, 2.5]
    mins = [10.0, -20.0, 5.0]
    nospace = [("type", "short"), ("dimension", "3"), ("sizes", " ".join(map(str, dims))),
               ("spacings", " ".join(map(str, spacing))), ("axis mins", " ".join(map(str, mins))),
               ("centers", "cell cell cell"), ("endian", "little"), ("encoding", "raw")]
    expected = np.diag([-spacing[0], -spacing[1], spacing[2], 1.0])
    expected[:3, 3] = [-(mins[0] + spacing[0] / 2), -(mins[1] + spacing[1] / 2), mins[2] + spacing[2] / 2]
    good("no_space_spacings.nrrd", nospace, labels.astype("<i2").tobytes(), expected)

    # Broken files: (name, header fields, payload, word the refusal must hold).
    base = spatial_fields("LPS", lps)
    payload = labels.astype("<i2").tobytes()

    def bad(name, content, expect):
        with open(os.path.join(folder, name), "wb") as f:
            f.write(content)
        manifest["bad"][name] = expect

    def replace(fields, key, value):
        return [(k, value if k == key else v) for k, v in fields if value is not None or k != key]

    bad("truncated_raw.nrrd", header_text(base) + payload[:-10], "voxel data")
    bad("truncated_gzip.nrrd", header_text(replace(base, "encoding", "gzip")) +
        gzip.compress(payload)[:-20], "voxel data")
    # teem 1.12's bzip2 reader lost 3.7 MB on each of these (no BZ2_bzReadClose on its error path).
    bzip2_base = replace(base, "encoding", "bzip2")
    bad("truncated_bzip2.nrrd", header_text(bzip2_base) + bz2.compress(payload)[:-20], "voxel data")
    damaged = bytearray(bz2.compress(payload))
    for at in range(len(damaged) // 2, len(damaged) // 2 + 8):
        damaged[at] ^= 0x5A
    bad("damaged_bzip2.nrrd", header_text(bzip2_base) + bytes(damaged), "damaged")
    bad("short_bzip2.nrrd", header_text(replace(bzip2_base, "sizes", "6 5 5")) + bz2.compress(payload),
        "header declares")
    bad("skip_past_end_bzip2.nrrd", header_text(bzip2_base + [("byte skip", "100000")]) +
        bz2.compress(payload), "header declares")
    bad("not_bzip2.nrrd", header_text(bzip2_base) + payload, "not bzip2")
    # One bit of the deflate data flipped: teem 1.12 read this as wrong voxels (its gzip reader
    # stops once the voxels are filled, before gzip's CRC; 82 of the 640 one-bit flips past the gzip header of this
    # payload read wrong), and lost 56 KB on each truncated gzip payload.
    damaged = bytearray(gzip.compress(payload, mtime=0))
    damaged[45] ^= 0x04
    bad("damaged_gzip.nrrd", header_text(replace(base, "encoding", "gzip")) + bytes(damaged), "damaged")
    bad("bad_magic.nrrd", b"NRRX0004\n" + header_text(base)[9:] + payload, "NRRD")
    bad("nifti_named_nrrd.nrrd", b"\x5c\x01\x00\x00" + bytes(344) + payload, "NRRD")
    bad("unknown_space.nrrd", header_text(replace(base, "space", "upside-down")) + payload, "space")
    bad("scanner_space.nrrd", header_text(replace(base, "space", "scanner-xyz")) + payload,
        "patient orientation")
    bad("right_handed_space.nrrd", header_text(replace(base, "space", "3D-right-handed")) + payload,
        "patient orientation")
    bad("unknown_encoding.nrrd", header_text(replace(base, "encoding", "zstd")) + payload, "encoding")
    bad("missing_sizes.nrrd", header_text(replace(base, "sizes", None)) + payload, "sizes")
    bad("bad_sizes.nrrd", header_text(replace(base, "sizes", "6 five 4")) + payload, "sizes")
    bad("unknown_type.nrrd", header_text(replace(base, "type", "quaternion")) + payload, "type")
    bad("block_type.nrrd", header_text(replace(base, "type", "block") + [("block size", "2")]) +
        payload, "block")
    two_d = [("type", "short"), ("dimension", "2"), ("sizes", "6 5"), ("spacings", "1 1"),
             ("endian", "little"), ("encoding", "raw")]
    bad("two_d.nrrd", header_text(two_d) + payload[:60], "axes")
    bad("no_voxel_size.nrrd", header_text([("type", "short"), ("dimension", "3"),
                                           ("sizes", "6 5 4"), ("endian", "little"),
                                           ("encoding", "raw")]) + payload, "voxel size")
    singular = replace(base, "space directions", "(1,0,0) (2,0,0) (0,0,1)")
    bad("singular_directions.nrrd", header_text(singular) + payload, "singular")
    bad("float_fraction.nrrd", header_text(replace(base, "type", "float")) +
        (labels.astype("<f4") + 0.25).tobytes(), "non-integer")
    nan = labels.astype("<f4")
    nan.ravel()[3] = np.nan
    bad("float_nan.nrrd", header_text(replace(base, "type", "float")) + nan.tobytes(), "NaN")
    bad("huge_sizes.nrrd", header_text(replace(replace(base, "sizes", "4000 4000 4000"), "encoding", "gzip")) +
        gzip.compress(payload), "memory cap")
    four = [("type", "short"), ("dimension", "4"), ("space", "left-posterior-superior"),
            ("sizes", "2 6 5 4"), ("space directions", "none " + " ".join(vec(lps * directions[:, a]) for a in range(3))),
            ("kinds", "list domain domain domain"), ("endian", "little"), ("encoding", "raw")]
    bad("four_d_plain.nrrd", header_text(four) + payload + payload, "layers")
    bad("empty.nrrd", b"", "NRRD")
    # teem's error buffer is 1,025 bytes: quoting a long malformed line must not abort the reader.
    bad("long_malformed_line.nrrd", header_text(base + [("Segment0_Tags", "x" * 1500)]) + payload,
        "characters long")
    bad("header_only.nrrd", header_text(base), "truncated")

    # Slicer segmentations written here by hand: three layers, overlaps, old format, faults.
    seg_dims = (7, 6, 5)
    grid = np.indices(seg_dims[::-1])  # (k, j, i)
    k, j, i = grid
    layer0 = np.zeros(seg_dims[::-1], dtype=np.uint8)
    layer0[i < 3] = 4          # "Tissue" (value 4 in layer 0)
    layer0[i >= 5] = 9         # "Right lung" (value 9 in layer 0)
    layer1 = np.zeros_like(layer0)
    layer1[(j >= 2) & (j <= 4)] = 1  # "Sphere" overlaps both
    layer2 = np.zeros_like(layer0)
    layer2[k == 0] = 2         # "Plate" overlaps everything in slice 0
    stack = np.stack([layer0, layer1, layer2], axis=-1)  # layer axis fastest: numpy last
    seg_dirs = [(-2.0, 0, 0), (0, -3.0, 0), (0, 0, 4.0)]
    seg_origin = (50.0, 60.0, -30.0)

    def seg_fields(sizes, dimension, kinds, directions_text, encoding="gzip"):
        return [("type", "unsigned char"), ("dimension", str(dimension)),
                ("space", "left-posterior-superior"), ("sizes", sizes),
                ("space directions", directions_text), ("kinds", kinds),
                ("encoding", encoding), ("space origin", vec(seg_origin))]

    def seg_keys(segments):
        keys = []
        for n, (name, layer, value) in enumerate(segments):
            keys += [(f"Segment{n}_ID", f"Segment_{n + 1}"), (f"Segment{n}_Name", name),
                     (f"Segment{n}_Color", "0.5 0.25 1")]
            if layer is not None:
                keys.append((f"Segment{n}_Layer", str(layer)))
            if value is not None:
                keys.append((f"Segment{n}_LabelValue", str(value)))
        return keys + [("Segmentation_MasterRepresentation", "Binary labelmap")]

    directions4 = "none " + " ".join(vec(d) for d in seg_dirs)
    directions3 = " ".join(vec(d) for d in seg_dirs)
    segments = [("Tissue", 0, 4), ("Right  lung", 0, 9), ("Sphere", 1, 1), ("Plate", 2, 2)]
    layered = seg_fields("3 7 6 5", 4, "list domain domain domain", directions4)
    write(os.path.join(folder, "layered.seg.nrrd"), layered, gzip.compress(stack.tobytes()),
          seg_keys(segments))
    manifest["segmentations"]["layered.seg.nrrd"] = describe(os.path.join(folder, "layered.seg.nrrd"))
    single = seg_fields("7 6 5", 3, "domain domain domain", directions3)
    write(os.path.join(folder, "single_layer.seg.nrrd"), single, gzip.compress(layer0.tobytes()),
          seg_keys(segments[:2]))
    manifest["segmentations"]["single_layer.seg.nrrd"] = describe(os.path.join(folder, "single_layer.seg.nrrd"))
    # Also named .nrrd: the Segment fields, not the name, make it a segmentation.
    write(os.path.join(folder, "segmentation_named_plain.nrrd"), single,
          gzip.compress(layer0.tobytes()), seg_keys(segments[:2]))
    manifest["segmentations"]["segmentation_named_plain.nrrd"] = describe(
        os.path.join(folder, "segmentation_named_plain.nrrd"))
    # Before shared layers: one binary layer per segment, no Layer or LabelValue fields.
    binary = np.stack([(layer0 == 4), (layer0 == 9), (layer1 == 1)], axis=-1).astype(np.uint8)
    old = seg_fields("3 7 6 5", 4, "list domain domain domain", directions4)
    write(os.path.join(folder, "old_format.seg.nrrd"), old, gzip.compress(binary.tobytes()),
          seg_keys([("Tissue", None, None), ("Right lung", None, None), ("Sphere", None, None)]))
    manifest["old_format"] = {"file": "old_format.seg.nrrd",
                              "voxel_count": [int((layer0 == 4).sum()), int((layer0 == 9).sum()),
                                              int((layer1 == 1).sum())]}

    def bad_seg(name, segs, data=stack, fields=layered, expect=""):
        write(os.path.join(folder, name), fields, gzip.compress(data.tobytes()), seg_keys(segs))
        manifest["bad"][name] = expect

    bad_seg("layer_out_of_range.seg.nrrd", [("Tissue", 0, 4), ("Right lung", 0, 9), ("Sphere", 3, 1)],
            expect="layer 3")
    bad_seg("duplicate_value.seg.nrrd", [("Tissue", 0, 4), ("Right lung", 0, 4), ("Sphere", 1, 1),
                                         ("Plate", 2, 2)], expect="both claim")
    bad_seg("unclaimed_value.seg.nrrd", [("Tissue", 0, 4), ("Sphere", 1, 1), ("Plate", 2, 2)],
            expect="value 9 in layer 0")
    bad_seg("background_value.seg.nrrd", [("Tissue", 0, 0)], expect="background")
    bad_seg("bad_layer_field.seg.nrrd", [("Tissue", "x", 4)], expect="Segment0_Layer")
    write(os.path.join(folder, "no_segments.seg.nrrd"), single, gzip.compress(layer0.tobytes()))
    manifest["bad"]["no_segments.seg.nrrd"] = "Segment<N>_"
    with open(os.path.join(folder, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)


def dump(path, out):
    fields, keys, array = read_array(path)
    array.astype(np.int32).tofile(out)


if __name__ == "__main__":
    command = sys.argv[1]
    if command == "describe":
        print(json.dumps([describe(p) for p in sys.argv[2:]]))
    elif command == "make":
        make(sys.argv[2])
    elif command == "dump":
        dump(sys.argv[2], sys.argv[3])
    else:
        sys.exit(f"unknown command {command}")
