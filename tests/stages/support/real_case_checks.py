"""The mesh checks shared by the real-map case tests (support/mesh_real_case.sh): the count, no
inverted element, every mapped organ meshed, every node inside the cleaned map's world box and
inside the input map's world box (from nibabel, or for .nrrd files the independent reader
tests/segmentation/nrrd_peer.py), to 0.5 mm: the segment stage's surrounding tissue and resampled
grid stay within the input's extent."""
import importlib.util
import json

import meshio
import meshio.vtu._vtu
import nibabel as nib
import numpy as np

# meshio 5 refuses VTK string arrays (the VTU's SPACE field data); read them as their bytes.
meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", np.uint8)


def box(affine, dims):
    corners = np.array([[i, j, k] for i in (-0.5, dims[0] - 0.5) for j in (-0.5, dims[1] - 0.5)
                        for k in (-0.5, dims[2] - 0.5)])
    world = nib.affines.apply_affine(affine, corners)
    return world.min(0) - 0.5, world.max(0) + 0.5


class MeshChecks:
    def __init__(self, case, source, peer_path):
        self.case, self.problems = case, []
        rows = open(f"{case}/segment/organs.csv").read().split()[1:]
        self.ids = {int(l.split(",")[0]): l.split(",")[1] for l in rows}
        self.organs = [l.split(",")[1] for l in rows]
        # The input's world box, from a reader other than ours; the cleaned map's from nibabel.
        if source.endswith(".nrrd"):
            spec = importlib.util.spec_from_file_location("nrrd_peer", peer_path)
            peer = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(peer)
            truth = peer.describe(source)
            self.input_box = box(np.asarray(truth["voxel_to_world"]), truth["dims"][-3:])
        else:
            img = nib.load(source)
            self.input_box = box(img.affine, img.shape[:3])
        self.clean = nib.load(f"{case}/segment/labels_clean.nii.gz")
        self.clean_box = box(self.clean.affine, self.clean.shape[:3])

    def inside(self, what, p, b):
        if len(p) and not ((p >= b[0]).all() and (p <= b[1]).all()):
            self.problems.append(f"{what} outside {b[0].round(1)}..{b[1].round(1)}: "
                                 f"{p.min(0).round(1)}..{p.max(0).round(1)}")

    def mesh(self):
        """The mesh's checks (module docstring)."""
        q = json.load(open(f"{self.case}/mesh/mesh_quality.json"))
        if abs(q["tets"] / 35000 - 1) > 0.10:
            self.problems.append(f"{q['tets']} tetrahedra, not 35,000 +- 10%")
        if q["inverted_tets"] != 0:
            self.problems.append(f"{q['inverted_tets']} inverted tetrahedra")
        meshed = {o["organ"]: o["tets"] for o in q["organs"]}
        missing = [o for o in self.organs if meshed.get(o, 0) <= 0]
        if missing:
            self.problems.append(f"organs without tetrahedra: {missing}")
        m = meshio.read(f"{self.case}/mesh/mesh.vtu")
        self.inside("mesh", m.points, self.clean_box)
        self.inside("mesh (against the input's box)", m.points, self.input_box)
        return q
