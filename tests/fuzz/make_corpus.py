#!/usr/bin/python3
"""Seed corpus for the fuzz targets, generated (never committed as binaries).

    make_corpus.py SOURCE_DIR SHARED_DIR OUT_DIR

OUT_DIR/<target>/ gets small, valid inputs: NIfTI seeds cropped from the real label maps in
SHARED_DIR/data/real (their headers and affines as those tools wrote them) and small nibabel
volumes of every datatype and byte order; the bundled CSV tables, scenarios and pipeline file;
a few-tetrahedron MSH 4.1 mesh written by gmsh's Python API in ProstaSim's layout. Deterministic.
"""
import bz2
import gzip
import json
import os
import shutil
import sys

import numpy as np
import nibabel as nib

SOURCE, SHARED, OUT = sys.argv[1], sys.argv[2], sys.argv[3]
REAL = os.path.join(SHARED, "data", "real")


def folder(target):
    path = os.path.join(OUT, target)
    os.makedirs(path, exist_ok=True)
    return path


def nifti_bytes(image):
    """An image as .nii bytes (nibabel writes to a file; read it back)."""
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, ".scratch.nii")
    nib.save(image, path)
    with open(path, "rb") as f:
        data = f.read()
    os.remove(path)
    return data


def save_nifti_seeds(target, name, data):
    """Plain bytes, and the gzip form (the targets read gzip seeds as .nii.gz)."""
    with open(os.path.join(folder(target), name + ".nii"), "wb") as f:
        f.write(data)
    with open(os.path.join(folder(target), name + ".nii.gz"), "wb") as f:
        f.write(gzip.compress(data, compresslevel=9, mtime=0))




def nifti_seeds():
    rng = np.random.default_rng(13)
    for real in sorted(os.listdir(REAL)) if os.path.isdir(REAL) else []:
        if not (real.endswith(".nii") or real.endswith(".nii.gz")):
            continue
        image = nib.load(os.path.join(REAL, real))
        data = np.asanyarray(image.dataobj)
        # The corner that holds labels: around the centre of the labelled voxels.
        nonzero = np.argwhere(data != 0)
        centre = nonzero.mean(axis=0).astype(int) if len(nonzero) else np.array(data.shape) // 2
        lo = [max(0, c - 6) for c in centre[:3]]
        hi = [min(n, l + 12) for l, n in zip(lo, data.shape[:3])]
        block = np.ascontiguousarray(data[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]])
        kind = nib.Nifti2Image if isinstance(image, nib.Nifti2Image) else nib.Nifti1Image
        small = kind(block, image.affine, image.header.copy())
        stem = real.replace(".nii.gz", "").replace(".nii", "")
        for target in ("fuzz_nifti_labels", "fuzz_nifti_intensity"):
            save_nifti_seeds(target, "real_" + stem, nifti_bytes(small))
    affine = np.array([[0.9, 0.1, 0.0, -20.0], [-0.1, 0.9, 0.0, 15.0], [0.0, 0.0, 2.5, 7.5],
                       [0.0, 0.0, 0.0, 1.0]])
    labels = rng.integers(0, 6, size=(6, 5, 4))
    for dtype in ("uint8", "int16", "<u2", ">i2", "<i4", ">i4", ">u8", "float32", ">f8"):
        for version, kind in ((1, nib.Nifti1Image), (2, nib.Nifti2Image)):
            image = kind(labels.astype(dtype), affine)
            image.header.set_data_dtype(np.dtype(dtype))
            if version == 1 and dtype == "int16":
                image.set_qform(affine, code=1)
                image.set_sform(None, code=0)
            name = "labels_v{}_{}".format(version, dtype.replace("<", "le_").replace(">", "be_"))
            save_nifti_seeds("fuzz_nifti_labels", name, nifti_bytes(image))
    intensities = rng.normal(300.0, 40.0, size=(5, 4, 3))
    for dtype in ("float32", ">f4", "float64", "int16", "uint8"):
        image = nib.Nifti1Image(intensities.astype(dtype), affine)
        image.header.set_slope_inter(0.5, 10.0) if dtype in ("int16", "uint8") else None
        name = "mr_{}".format(dtype.replace("<", "le_").replace(">", "be_"))
        save_nifti_seeds("fuzz_nifti_intensity", name, nifti_bytes(image))


def copy_seeds(target, files):
    for path in files:
        if os.path.isfile(path):
            shutil.copy(path, os.path.join(folder(target), os.path.basename(path)))


def table_seeds():
    data = os.path.join(SOURCE, "data")
    tables = [os.path.join(data, "organs.csv"), os.path.join(data, "materials.csv")]
    tables += [os.path.join(data, "label_tables", n) for n in os.listdir(os.path.join(data, "label_tables"))]
    tables += [os.path.join(data, "measured", n) for n in os.listdir(os.path.join(data, "measured"))
               if n.endswith(".csv")]
    for path in tables:
        # The first 40 lines: enough of each layout, small enough to mutate quickly.
        with open(path) as f:
            head = "".join(f.readlines()[:40])
        with open(os.path.join(folder("fuzz_csv_tables"), os.path.basename(path)), "w") as out:
            out.write(head)


def measurement_seeds():
    """Markers, tip and force files as the stages write and read them, and unit variants."""
    out = folder("fuzz_measurement_csv")
    measured = os.path.join(SOURCE, "data", "measured")
    for name in sorted(os.listdir(measured)):
        if name.endswith(".csv"):
            with open(os.path.join(measured, name)) as f:
                head = "".join(f.readlines()[:30])
            with open(os.path.join(out, name), "w") as g:
                g.write(head)
    seeds = {
        "definitions.csv": "marker,x_mm,y_mm,z_mm\n1,0,5,-12\n2,10,5,-12\n",
        "time_ms.csv": "time_ms,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n0,1,1,2,3,0,0,0\n500,1,1,2,3,0,0.1,0\n",
        "trajectory.csv": "time_s,displacement_mm\n0,0\n1,0.5\n2,0.5\n",
        "tip_cm.csv": "time_s,depth_cm,x_cm,y_cm,z_cm\n0,0,0,0,0\n",
    }
    for name, text in seeds.items():
        with open(os.path.join(out, name), "w") as f:
            f.write(text)


def toml_seeds():
    out = folder("fuzz_pipeline_toml")
    shutil.copy(os.path.join(SOURCE, "data", "pipeline", "default.toml"), out)
    with open(os.path.join(out, "case_override.toml"), "w") as f:
        f.write('[stages.mesh.parameters]\nfacet_size_mm = 4.0\ntarget_tets = 20000\n\n'
                '[stages.simulate_insertion]\nenabled = false\n')
    with open(os.path.join(out, "own_stage.toml"), "w") as f:
        f.write('use_defaults = false\noption_style = "snake"\n[stages.a]\n'
                'executable = "bin/a"\noutputs = { x = "x.txt" }\nparameters = { level = 1, '
                'names = ["p", "q"], quick = true }\nargs = ["--out", "{out.x}", "{params}", '
                '["--maybe", "{in.missing}"]]\n')


def json_seeds():
    data = os.path.join(SOURCE, "data")
    copy_seeds("fuzz_segmentation_json", [os.path.join(data, "phantom", "default.json")])
    scenarios = [os.path.join(data, "scenarios", n) for n in os.listdir(os.path.join(data, "scenarios"))]
    copy_seeds("fuzz_solver_json", scenarios + [os.path.join(data, "measured", "truth.json")])
    with open(os.path.join(folder("fuzz_solver_json"), "effects.json"), "w") as f:
        json.dump({"boundary_penalty": [0.5], "bevel_curvature": {"curvature_per_mm": 0.002,
                                                                  "onset_depth_mm": 10}}, f)


def msh_seeds():
    import gmsh
    out = folder("fuzz_msh")
    gmsh.initialize([], False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("seed")
    nodes = [0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1]
    gmsh.model.addDiscreteEntity(3, 2)
    gmsh.model.addDiscreteEntity(3, 5)
    gmsh.model.mesh.addNodes(3, 2, [1, 2, 3, 4, 5], nodes)
    gmsh.model.mesh.addElementsByType(2, 4, [1], [1, 2, 3, 4])
    gmsh.model.mesh.addElementsByType(5, 4, [2], [2, 3, 4, 5])
    for tag, name in ((2, "prostate"), (5, "bladder")):
        gmsh.model.addPhysicalGroup(3, [tag], tag)
        gmsh.model.setPhysicalName(3, tag, name)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", 0)
    gmsh.write(os.path.join(out, "two_organs.msh"))
    gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
    gmsh.write(os.path.join(out, "two_organs_v22.msh"))
    gmsh.finalize()


def nrrd_seeds():
    """The real 3D Slicer .seg.nrrd files and small hand-written NRRDs: raw, gzip, bzip2 and ascii
    encodings, a 4-D layered segmentation, a detached header naming the data file the target writes."""
    out = folder("fuzz_nrrd")
    copy_seeds("fuzz_nrrd", [os.path.join(REAL, "slicer", n) for n in
                             ("Segmentation.seg.nrrd", "SegmentationOverlapping.seg.nrrd")])
    frame = ("space: left-posterior-superior\nspace directions: (1.5,0,0) (0,1.5,0) (0,0,3)\n"
             "space origin: (-10,20,5)\n")
    voxels = bytes([0, 1, 1, 2, 0, 2, 1, 0])
    def write(name, header, payload):
        with open(os.path.join(out, name), "wb") as f:
            f.write(header.encode() + b"\n" + payload)
    base = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n" + frame
    write("raw.nrrd", base + "encoding: raw\n", voxels)
    write("gzip.nrrd", base + "encoding: gzip\n", gzip.compress(voxels, mtime=0))
    write("bzip2.nrrd", base + "encoding: bzip2\n", bz2.compress(voxels))
    write("ascii.nrrd", base + "encoding: ascii\n", b" ".join(b"%d" % v for v in voxels) + b"\n")
    layered = ("NRRD0004\ntype: uint8\ndimension: 4\nsizes: 2 2 2 2\nkinds: list domain domain domain\n"
               "space: left-posterior-superior\nspace directions: none (1.5,0,0) (0,1.5,0) (0,0,3)\n"
               "space origin: (-10,20,5)\nencoding: raw\n"
               "Segment0_ID:=prostate\nSegment0_Name:=prostate\nSegment0_Layer:=0\nSegment0_LabelValue:=1\n"
               "Segment0_Color:=0.9 0.7 0.6\nSegment1_ID:=bladder\nSegment1_Name:=bladder\nSegment1_Layer:=1\n"
               "Segment1_LabelValue:=1\nSegment1_Color:=0.8 0.8 0.3\n")
    write("layered.seg.nrrd", layered, bytes([0, 1, 1, 0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 1]))
    # fuzz_nrrd writes voxels.raw (8 bytes) beside each input it reads.
    write("detached.nhdr", base + "encoding: raw\ndata file: voxels.raw\n", b"")


if __name__ == "__main__":
    nifti_seeds()
    table_seeds()
    measurement_seeds()
    toml_seeds()
    json_seeds()
    msh_seeds()
    nrrd_seeds()
    counts = {t: len(os.listdir(os.path.join(OUT, t))) for t in sorted(os.listdir(OUT))
              if os.path.isdir(os.path.join(OUT, t))}
    print("fuzz corpus in {}: {}".format(OUT, counts))
