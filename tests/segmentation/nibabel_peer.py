#!/usr/bin/python3
"""nibabel as the independent peer of ProstaSim's NIfTI reader and writer.

  nibabel_peer.py describe FILE...        JSON list: affine, shape, header version and codes
  nibabel_peer.py make DIR                writes test volumes (every integer dtype, both byte
                                          orders, NIfTI-2, 4-D, scaled, broken files) and
                                          DIR/manifest.json describing them
  nibabel_peer.py dump FILE RAW           voxels (scaled, as float64, x fastest) into RAW

Run with /usr/bin/python3 (Debian's python3-nibabel).
"""
import gzip
import json
import os
import sys

import nibabel as nib
import numpy as np

NIBABEL_DATA = os.path.join(os.path.dirname(nib.__file__), "tests", "data")

OBLIQUE = np.array([[0.6, 0.0, 0.0, -98.1661],
                    [0.0, 0.5744, 1.1561, -105.4667],
                    [0.0, -0.1734, 3.8293, -39.1754],
                    [0.0, 0.0, 0.0, 1.0]])


def describe(path):
    img = nib.load(path)
    header = img.header
    entry = {"file": path, "class": type(img).__name__, "shape": list(img.shape),
             "affine": img.affine.tolist()}
    for key in ("sform_code", "qform_code", "intent_code"):
        if key in header:
            entry[key] = int(header[key])
    entry["version"] = 2 if isinstance(header, nib.Nifti2Header) else 1
    entry["dtype"] = str(header.get_data_dtype())
    return entry


def labels_volume(shape, low, high, seed):
    rng = np.random.default_rng(seed)
    return rng.integers(low, high, size=shape, endpoint=True)


def save(img, path, manifest, **facts):
    nib.save(img, path)
    entry = {"file": path}
    entry.update(facts)
    manifest[os.path.basename(path)] = entry


def make(folder):
    os.makedirs(folder, exist_ok=True)
    manifest = {}
    shape = (7, 5, 4)
    dtypes = ["int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64"]
    for name in dtypes:
        info = np.iinfo(name)
        low = max(int(info.min), -(2 ** 31))
        high = min(int(info.max), 2 ** 31 - 1)
        data = labels_volume(shape, low, high, seed=len(name)).astype(name)
        data.flat[0] = low
        data.flat[1] = high
        for order in ("<", ">"):
            header = nib.Nifti1Header(endianness=order)
            header.set_data_dtype(name)
            img = nib.Nifti1Image(data, OBLIQUE, header)
            img.set_sform(OBLIQUE, code=1)
            img.set_qform(OBLIQUE, code=1)
            suffix = "le" if order == "<" else "be"
            for ext in (".nii", ".nii.gz"):
                path = os.path.join(folder, f"labels_{name}_{suffix}{ext}")
                save(img, path, manifest, kind="label", dtype=name)
        # NIfTI-2, one volume.
        img2 = nib.Nifti2Image(data, OBLIQUE, dtype=name)
        save(img2, os.path.join(folder, f"labels_{name}_nifti2.nii.gz"), manifest, kind="label",
             dtype=name, version=2)
    # Values that do not fit in int32 labels.
    big = np.zeros(shape, dtype="int64")
    big.flat[3] = 2 ** 40
    save(nib.Nifti1Image(big, OBLIQUE, dtype="int64"), os.path.join(folder, "labels_int64_too_big.nii"),
         manifest, kind="refuse", reason="32 bits")
    # Float label maps: exact integers accepted, fractions and NaN refused.
    integral = labels_volume(shape, 0, 6, seed=3).astype("float32")
    save(nib.Nifti1Image(integral, OBLIQUE), os.path.join(folder, "labels_float_integral.nii"),
         manifest, kind="label", dtype="float32")
    fraction = integral.copy()
    fraction.flat[10] = 2.5
    save(nib.Nifti1Image(fraction, OBLIQUE), os.path.join(folder, "labels_float_fraction.nii"),
         manifest, kind="refuse", reason="non-integer")
    with_nan = integral.copy()
    with_nan.flat[11] = np.nan
    save(nib.Nifti1Image(with_nan, OBLIQUE), os.path.join(folder, "labels_float_nan.nii.gz"),
         manifest, kind="refuse", reason="NaN")
    # Scaled integers: value * 2 + 1 (nibabel applies scl_slope/scl_inter; so must we).
    scaled = nib.Nifti1Image(labels_volume(shape, 0, 9, seed=5).astype("int16"), OBLIQUE)
    scaled.header.set_slope_inter(2.0, 1.0)
    save(scaled, os.path.join(folder, "labels_scaled.nii"), manifest, kind="label",
         dtype="int16")
    # qform only, and neither (pixdim fallback).
    qonly = nib.Nifti1Image(labels_volume(shape, 0, 6, seed=6).astype("uint8"), None)
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    qaffine = np.eye(4)
    qaffine[:3, :3] = rotation @ np.diag([0.8, 0.9, 2.5])
    qaffine[:3, 3] = [10.0, -20.0, 30.5]
    qonly.set_qform(qaffine, code=1)
    qonly.set_sform(None, code=0)
    save(qonly, os.path.join(folder, "labels_qform_only.nii"), manifest, kind="label",
         dtype="uint8")
    nocode = nib.Nifti1Image(labels_volume(shape, 0, 6, seed=7).astype("uint8"), None)
    nocode.header.set_zooms((1.5, 2.0, 3.0))
    nocode.set_qform(None, code=0)
    nocode.set_sform(None, code=0)
    nocode.header.set_zooms((1.5, 2.0, 3.0))
    save(nocode, os.path.join(folder, "labels_no_frame.nii"), manifest, kind="label",
         dtype="uint8", pixdim_affine=np.diag([1.5, 2.0, 3.0, 1.0]).tolist())
    # 4-D: one volume accepted, two refused; 5-D refused.
    one = labels_volume(shape + (1,), 0, 6, seed=8).astype("int16")
    save(nib.Nifti1Image(one, OBLIQUE), os.path.join(folder, "labels_4d_one_volume.nii.gz"),
         manifest, kind="label", dtype="int16")
    two = labels_volume(shape + (2,), 0, 6, seed=9).astype("int16")
    save(nib.Nifti1Image(two, OBLIQUE), os.path.join(folder, "labels_4d_two_volumes.nii.gz"),
         manifest, kind="refuse", reason="volumes")
    five = labels_volume(shape + (1, 3), 0, 6, seed=10).astype("int16")
    save(nib.Nifti1Image(five, OBLIQUE), os.path.join(folder, "labels_5d.nii"), manifest,
         kind="refuse", reason="dimensions")
    # A one-volume NIfTI-2 cut from nibabel's own example_nifti2 (which has two volumes).
    example2 = nib.load(os.path.join(NIBABEL_DATA, "example_nifti2.nii.gz"))
    first = nib.Nifti2Image(np.asanyarray(example2.dataobj)[..., 0], example2.affine,
                            example2.header)
    save(first, os.path.join(folder, "example_nifti2_first_volume.nii.gz"), manifest,
         kind="label", dtype="int16", version=2)
    # Broken files.
    source = os.path.join(folder, "labels_int16_le.nii")
    raw = open(source, "rb").read()
    for name, content, reason in (("truncated_data.nii", raw[:-17], "truncated"),
                                  ("truncated_header.nii", raw[:200], "truncated"),
                                  ("not_nifti.nii", b"hello, I am not an image\n" * 40, "not a NIfTI"),
                                  ("empty.nii", b"", "truncated")):
        path = os.path.join(folder, name)
        open(path, "wb").write(content)
        manifest[name] = {"file": path, "kind": "refuse", "reason": reason}
    path = os.path.join(folder, "truncated_data.nii.gz")
    with gzip.open(path, "wb") as out:
        out.write(raw[:-17])
    manifest["truncated_data.nii.gz"] = {"file": path, "kind": "refuse", "reason": "truncated"}
    path = os.path.join(folder, "truncated_gzip_stream.nii.gz")
    compressed = open(os.path.join(folder, "labels_int16_le.nii.gz"), "rb").read()
    open(path, "wb").write(compressed[: len(compressed) // 2])
    manifest["truncated_gzip_stream.nii.gz"] = {"file": path, "kind": "refuse",
                                                "reason": "truncated"}
    # Dimensions whose product overflows / exceeds the memory cap (header only, no data).
    for name, dims in (("overflow_dims.nii", [7, 32767, 32767, 32767, 32767, 32767, 32767, 32767]),
                       ("huge_dims.nii", [3, 4000, 4000, 4000, 1, 1, 1, 1])):
        header = nib.Nifti1Header()
        header.set_data_dtype("uint8")
        hdr_bytes = bytearray(header.binaryblock)
        np.frombuffer(hdr_bytes, dtype="<i2", count=8, offset=40)[:] = 0
        view = np.ndarray((8,), dtype="<i2", buffer=hdr_bytes, offset=40)
        view[:] = dims
        path = os.path.join(folder, name)
        open(path, "wb").write(bytes(hdr_bytes) + b"\0" * 4 + b"\0" * 64)
        manifest[name] = {"file": path, "kind": "refuse",
                          "reason": "overflow" if name.startswith("overflow") else "memory cap"}
    for entry in manifest.values():
        if entry["kind"] == "label":
            entry.update(describe(entry["file"]))
            dump(entry["file"], entry["file"] + ".f64")
            entry["raw"] = entry["file"] + ".f64"
    with open(os.path.join(folder, "manifest.json"), "w") as out:
        json.dump(manifest, out, indent=1)


def dump(path, raw_path):
    img = nib.load(path)
    data = np.asanyarray(img.get_fdata(dtype=np.float64))
    data = data.reshape(data.shape[:3]) if data.ndim > 3 else data
    data.ravel(order="F").astype("<f8").tofile(raw_path)


def main():
    command = sys.argv[1]
    if command == "describe":
        print(json.dumps([describe(path) for path in sys.argv[2:]]))
    elif command == "make":
        make(sys.argv[2])
    elif command == "dump":
        dump(sys.argv[2], sys.argv[3])
    else:
        sys.exit(f"unknown command {command}")


if __name__ == "__main__":
    main()
