"""VideoPose3D's data files (Pavllo et al., CVPR 2019, ``facebookresearch/VideoPose3D``).

Three kinds of ``.npz``, each a pickled nested dict inside a 0-d object array:

- ``data_3d_h36m.npz``: ``positions_3d[subject][action]`` = ``(T, 32, 3)`` float, metres,
  Human3.6M world frame (Z up, like ours; the floor is near ``z = 0``), 50 fps.
- ``data_2d_h36m_<detector>.npz``: ``positions_2d[subject][action]`` = a list with one
  ``(T, 17, 2)`` pixel array per camera, in the order of :data:`H36M_CAMERA_IDS`, plus
  ``metadata`` = ``{layout_name, num_joints, keypoints_symmetry}`` (the ground-truth file
  has no ``layout_name``: it is ``h36m``).
- ``data_2d_custom_<name>.npz`` (``prepare_data_2d_custom.py``):
  ``positions_2d[video]['custom']`` = ``[(T, 17, 2)]`` COCO keypoints, and
  ``metadata['video_metadata'][video]`` = ``{'w': width, 'h': height}``.

Human3.6M sequences are named ``<subject>/<action>/<camera id>`` (source clip
``<subject>/<action>``), so 2D and 3D imports of the same data match by name. Cameras
come from the public Human3.6M calibration (:data:`H36M_INTRINSICS`,
:data:`H36M_EXTRINSICS`, as published with VideoPose3D); lens distortion is dropped, so
projecting 3D ground truth here differs from VideoPose3D's ``data_2d_h36m_gt`` by the
distortion (a few pixels at the image border). Custom videos get
:func:`posetriplet.camera.default_intrinsics` and an identity pose.

Reading these files needs ``allow_pickle``: only import files you trust.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from ..camera import default_intrinsics, project
from ..errors import InputError
from ..store import CAMERA_FIELDS, MotionSet
from .keypoints import DEFAULT_FPS, DEFAULT_MAX_GAP, check_poses_3d, clean_keypoints, open_npz

H36M_FPS = 50.0

#: The four Human3.6M cameras, in VideoPose3D's order.
H36M_CAMERA_IDS: tuple[str, ...] = ("54138969", "55011271", "58860488", "60457274")

#: Camera id -> ``(fx, fy, cx, cy, width, height)`` in pixels (Human3.6M calibration).
H36M_INTRINSICS: dict[str, tuple[float, ...]] = {
    "54138969": (1145.0494384765625, 1143.7811279296875, 512.54150390625, 515.4514770507812, 1000, 1002),
    "55011271": (1149.6756591796875, 1147.5916748046875, 508.8486328125, 508.0649108886719, 1000, 1000),
    "58860488": (1149.1407470703125, 1148.7989501953125, 519.8158569335938, 501.40264892578125, 1000, 1000),
    "60457274": (1145.5113525390625, 1144.77392578125, 514.9682006835938, 501.88201904296875, 1000, 1002),
}

#: Subject -> one ``(orientation, position)`` per camera: ``orientation`` is the
#: camera-to-world rotation as a quaternion ``(w, x, y, z)``, ``position`` the camera
#: centre in world millimetres (Human3.6M calibration; S2-S4 were never published).
H36M_EXTRINSICS: dict[str, tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]] = {
    "S1": (
        ((0.1407056450843811, -0.1500701755285263, -0.755240797996521, 0.6223280429840088),
         (1841.1070556640625, 4955.28466796875, 1563.4454345703125)),
        ((0.6157187819480896, -0.764836311340332, -0.14833825826644897, 0.11794740706682205),
         (1761.278564453125, -5078.0068359375, 1606.2650146484375)),
        ((0.14651472866535187, -0.14647851884365082, 0.7653023600578308, -0.6094175577163696),
         (-1846.7777099609375, 5215.04638671875, 1491.972412109375)),
        ((0.5834008455276489, -0.7853162288665771, 0.14548823237419128, -0.14749594032764435),
         (-1794.7896728515625, -3722.698974609375, 1574.8927001953125)),
    ),
    "S5": (
        ((0.1467377245426178, -0.162370964884758, -0.7551892995834351, 0.6178938746452332),
         (2097.3916015625, 4880.94482421875, 1605.732421875)),
        ((0.6159758567810059, -0.7626792192459106, -0.15728192031383514, 0.1189815029501915),
         (2031.7008056640625, -5167.93310546875, 1612.923095703125)),
        ((0.14291371405124664, -0.12907841801643372, 0.7678384780883789, -0.6110143065452576),
         (-1620.5948486328125, 5171.65869140625, 1496.43701171875)),
        ((0.5920479893684387, -0.7814217805862427, 0.1274748593568802, -0.15036417543888092),
         (-1637.1737060546875, -3867.3173828125, 1547.033203125)),
    ),
    "S6": (
        ((0.1337897777557373, -0.15692396461963654, -0.7571090459823608, 0.6198879480361938),
         (1935.4517822265625, 4950.24560546875, 1618.0838623046875)),
        ((0.6147197484970093, -0.7628812789916992, -0.16174767911434174, 0.11819244921207428),
         (1969.803955078125, -5128.73876953125, 1632.77880859375)),
        ((0.1529948115348816, -0.13529130816459656, 0.7646096348762512, -0.6112781167030334),
         (-1769.596435546875, 5185.361328125, 1476.993408203125)),
        ((0.5916101336479187, -0.7804774045944214, 0.12832270562648773, -0.1561593860387802),
         (-1721.668701171875, -3884.13134765625, 1540.4879150390625)),
    ),
    "S7": (
        ((0.1435241848230362, -0.1631336808204651, -0.7548328638076782, 0.6188824772834778),
         (1974.512939453125, 4926.3544921875, 1597.8326416015625)),
        ((0.6141672730445862, -0.7638262510299683, -0.1596645563840866, 0.1177929937839508),
         (1937.0584716796875, -5119.7900390625, 1631.5665283203125)),
        ((0.14550060033798218, -0.12874816358089447, 0.7660516500473022, -0.6127139329910278),
         (-1741.8111572265625, 5208.24951171875, 1464.8245849609375)),
        ((0.5912848114967346, -0.7821764349937439, 0.12445473670959473, -0.15196487307548523),
         (-1734.7105712890625, -3832.42138671875, 1548.5830078125)),
    ),
    "S8": (
        ((0.14110587537288666, -0.15589867532253265, -0.7561917304992676, 0.619644045829773),
         (2150.65185546875, 4896.1611328125, 1611.9046630859375)),
        ((0.6169601678848267, -0.7647668123245239, -0.14846350252628326, 0.11158157885074615),
         (2219.965576171875, -5148.453125, 1613.0440673828125)),
        ((0.1471444070339203, -0.13377119600772858, 0.7670128345489502, -0.6100369691848755),
         (-1571.2215576171875, 5137.0185546875, 1498.1761474609375)),
        ((0.5927824378013611, -0.7825870513916016, 0.12147816270589828, -0.14631995558738708),
         (-1476.913330078125, -3896.7412109375, 1547.97216796875)),
    ),
    "S9": (
        ((0.15540587902069092, -0.15548215806484222, -0.7532095313072205, 0.6199594736099243),
         (2044.45849609375, 4935.1171875, 1481.2275390625)),
        ((0.618784487247467, -0.7634735107421875, -0.14132238924503326, 0.11933968216180801),
         (1990.959716796875, -5123.810546875, 1568.8048095703125)),
        ((0.13357827067375183, -0.1367100477218628, 0.7689454555511475, -0.6100738644599915),
         (-1670.9921875, 5211.98583984375, 1528.387939453125)),
        ((0.5879399180412292, -0.7823407053947449, 0.1427614390850067, -0.14794869720935822),
         (-1696.04345703125, -3827.099853515625, 1591.4127197265625)),
    ),
    "S11": (
        ((0.15232472121715546, -0.15442320704460144, -0.7547563314437866, 0.6191070079803467),
         (2098.440185546875, 4926.5546875, 1500.278564453125)),
        ((0.6189449429512024, -0.7600917220115662, -0.15300633013248444, 0.1255258321762085),
         (2083.182373046875, -4912.1728515625, 1561.07861328125)),
        ((0.14943228662014008, -0.15650227665901184, 0.7681233882904053, -0.6026304364204407),
         (-1609.8153076171875, 5177.3359375, 1537.896728515625)),
        ((0.5894251465797424, -0.7818877100944519, 0.13991211354732513, -0.14715361595153809),
         (-1590.738037109375, -3854.1689453125, 1578.017578125)),
    ),
}

#: VideoPose3D ``layout_name`` -> our layout name.
VP3D_LAYOUTS = {"h36m": "h36m17", "coco": "coco17"}
#: ``keypoints_symmetry`` VideoPose3D writes for each layout (left joints, right joints).
VP3D_SYMMETRY = {
    "h36m": ([4, 5, 6, 11, 12, 13], [1, 2, 3, 14, 15, 16]),
    "coco": ([1, 3, 5, 7, 9, 11, 13, 15], [2, 4, 6, 8, 10, 12, 14, 16]),
}


def quaternion_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def h36m_camera(subject: str, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(intrinsics, image_size, rotation, translation)`` of Human3.6M camera ``index`` for
    ``subject``, in the project's convention (world-to-camera, metres)."""
    fx, fy, cx, cy, w, h = H36M_INTRINSICS[H36M_CAMERA_IDS[index]]
    orientation, position = H36M_EXTRINSICS[subject][index]
    # VideoPose3D's orientation turns camera axes into world axes: invert it.
    rotation = quaternion_to_matrix(orientation).T
    translation = -rotation @ (np.asarray(position) / 1000.0)
    return np.array([fx, fy, cx, cy]), np.array([w, h], dtype=np.float64), rotation, translation


# --- helpers ---------------------------------------------------------------------------

def _load_dict(data, key: str, path) -> dict:
    if key not in data.files:
        raise InputError(path, f"no {key!r} key: not a VideoPose3D file (keys: {', '.join(data.files[:5])})")
    try:
        value = data[key]
        value = value.item() if value.dtype == object and value.shape == () else value
    except Exception as e:  # unpickling a foreign object can raise anything
        raise InputError(path, f"key {key!r} is unreadable ({type(e).__name__})")
    if not isinstance(value, Mapping):
        raise InputError(path, f"{key!r} is a {type(value).__name__}, expected VideoPose3D's nested dict")
    return dict(value)


def _metadata_layout(metadata: Mapping, path, default: str) -> str:
    vp3d_name = metadata.get("layout_name", default)
    if vp3d_name not in VP3D_LAYOUTS:
        raise InputError(path, f"unknown layout {vp3d_name!r} in metadata; supported: "
                               f"{', '.join(VP3D_LAYOUTS)}")
    joints = metadata.get("num_joints")
    if joints is not None and int(joints) != 17:
        raise InputError(path, f"metadata says {joints} joints; layout {vp3d_name!r} has 17")
    symmetry = metadata.get("keypoints_symmetry")
    if symmetry is not None:
        try:
            given = tuple(sorted(int(j) for j in side) for side in symmetry)
        except (TypeError, ValueError):
            raise InputError(path, "metadata keypoints_symmetry is not two lists of joint indices")
        if given != tuple(sorted(side) for side in VP3D_SYMMETRY[vp3d_name]):
            raise InputError(path, f"metadata keypoints_symmetry {[list(s) for s in given]} does not "
                                   f"match the {vp3d_name!r} layout")
    return VP3D_LAYOUTS[vp3d_name]


def _selected(subjects: Iterable[str] | str | None, available, path) -> list[str]:
    if subjects is None:
        return list(available)
    wanted = [s.strip() for s in subjects.split(",")] if isinstance(subjects, str) else list(subjects)
    unknown = [s for s in wanted if s not in available]
    if unknown:
        raise InputError(path, f"subject(s) {', '.join(unknown)} not in the file "
                               f"(it has {', '.join(map(str, available))})")
    return wanted


def _known_subject(subject, path) -> None:
    if subject not in H36M_EXTRINSICS:
        raise InputError(path, f"subject {subject!r} has no public Human3.6M calibration "
                               f"(known: {', '.join(H36M_EXTRINSICS)})")


def _build(path, names, sources, sequences, cameras, rates, fmt, extra_attrs=None) -> MotionSet:
    if not names:
        raise InputError(path, "no sequences in the file")
    per_sequence: dict[str, np.ndarray] = {"fps": np.asarray(rates, dtype=np.float64)}
    if cameras:
        for i, key in enumerate(CAMERA_FIELDS):
            per_sequence[key] = np.stack([c[i] for c in cameras]).astype(np.float64)
    attrs = {"source_file": Path(path).name, "source_format": fmt, **(extra_attrs or {})}
    return MotionSet.from_sequences(names, sequences, per_sequence=per_sequence, sources=sources,
                                    fps=rates[0] if len(set(rates)) == 1 else None, attrs=attrs)


# --- importers -------------------------------------------------------------------------

def import_h36m_2d(path: str | Path, *, subjects=None, max_gap: int = DEFAULT_MAX_GAP) -> MotionSet:
    """A ``data_2d_h36m_*.npz``: one sequence per subject, action and camera.

    Keypoints in COCO layout (``layout_name == 'coco'``, e.g. Detectron's) are mapped to
    H36M-17; missing keypoints are repaired as in the keypoint npz.
    """
    path = Path(path)
    data = open_npz(path, allow_pickle=True)
    positions = _load_dict(data, "positions_2d", path)
    metadata = _load_dict(data, "metadata", path) if "metadata" in data.files else {}
    layout = _metadata_layout(metadata, path, default="h36m")
    names, sources, sequences, cameras, repaired = [], [], [], [], 0
    for subject in _selected(subjects, list(positions), path):
        _known_subject(subject, path)
        actions = positions[subject]
        if not isinstance(actions, Mapping):
            raise InputError(path, f"positions_2d[{subject!r}] is not a dict of actions")
        for action, views in actions.items():
            if not isinstance(views, (list, tuple)) or not 1 <= len(views) <= len(H36M_CAMERA_IDS):
                raise InputError(path, f"positions_2d[{subject!r}][{action!r}] must be a list of 1-4 "
                                       "per-camera arrays")
            for index, keypoints in enumerate(views):
                label = f"positions_2d[{subject!r}][{action!r}][{index}]"
                image_size = H36M_INTRINSICS[H36M_CAMERA_IDS[index]][4:]
                joints_2d, conf, count = clean_keypoints(path, label, keypoints, None, layout, max_gap, image_size)
                repaired += count
                names.append(f"{subject}/{action}/{H36M_CAMERA_IDS[index]}")
                sources.append(f"{subject}/{action}")
                sequences.append({"joints_2d": joints_2d, "confidence": conf})
                cameras.append(h36m_camera(subject, index))
    return _build(path, names, sources, sequences, cameras, [H36M_FPS] * len(names), "vp3d-h36m-2d",
                  {"layout": layout, "interpolated_keypoints": repaired})


def import_h36m_3d(path: str | Path, *, subjects=None, cameras: bool = True) -> MotionSet:
    """A ``data_3d_h36m.npz``: world joints, 32 -> 17 joints.

    With ``cameras`` (default) each action becomes one sequence per Human3.6M camera,
    named like the 2D import, with ``joints_3d`` (world), ``joints_3d_camera`` and the
    projected ``joints_2d`` (no lens distortion); otherwise one world-only sequence per
    action, named ``<subject>/<action>``.
    """
    path = Path(path)
    data = open_npz(path, allow_pickle=True)
    positions = _load_dict(data, "positions_3d", path)
    names, sources, sequences, cams = [], [], [], []
    for subject in _selected(subjects, list(positions), path):
        actions = positions[subject]
        if not isinstance(actions, Mapping):
            raise InputError(path, f"positions_3d[{subject!r}] is not a dict of actions")
        if cameras:
            _known_subject(subject, path)
        for action, joints in actions.items():
            label = f"positions_3d[{subject!r}][{action!r}]"
            arr = np.asarray(joints)
            layout = "h36m32" if arr.ndim == 3 and arr.shape[1] == 32 else "h36m17"
            if arr.ndim == 3 and arr.shape[1] not in (17, 32):
                raise InputError(path, f"{label} has {arr.shape[1]} joints, expected 32 (or 17)")
            world = check_poses_3d(path, label, arr, layout)
            if not cameras:
                names.append(f"{subject}/{action}")
                sources.append(f"{subject}/{action}")
                sequences.append({"joints_3d": world})
                continue
            for index, camera_id in enumerate(H36M_CAMERA_IDS):
                camera = h36m_camera(subject, index)
                cam = world @ camera[2].T + camera[3]
                names.append(f"{subject}/{action}/{camera_id}")
                sources.append(f"{subject}/{action}")
                sequences.append({"joints_3d": world, "joints_3d_camera": cam.astype(np.float32),
                                  "joints_2d": project(cam, camera[0]).astype(np.float32),
                                  "confidence": np.ones(world.shape[:2], dtype=np.float32)})
                cams.append(camera)
    return _build(path, names, sources, sequences, cams, [H36M_FPS] * len(names), "vp3d-h36m-3d")


def import_custom(path: str | Path, *, fps: float | None = None, max_gap: int = DEFAULT_MAX_GAP) -> MotionSet:
    """A ``data_2d_custom_*.npz`` (VideoPose3D's in-the-wild videos, COCO keypoints).

    The file records no frame rate: ``fps`` (default :data:`DEFAULT_FPS`) is used. Each
    video gets default intrinsics for its resolution and an identity camera pose.
    """
    path = Path(path)
    data = open_npz(path, allow_pickle=True)
    positions = _load_dict(data, "positions_2d", path)
    metadata = _load_dict(data, "metadata", path)
    layout = _metadata_layout(metadata, path, default="coco")
    videos: Any = metadata.get("video_metadata")
    if not isinstance(videos, Mapping):
        raise InputError(path, "metadata has no video_metadata dict (video -> {'w', 'h'})")
    rate = float(fps) if fps is not None else DEFAULT_FPS
    if rate <= 0:
        raise InputError(path, f"fps must be positive, got {rate}")
    names, sequences, cameras, repaired = [], [], [], 0
    for video, entry in positions.items():
        if not isinstance(entry, Mapping) or "custom" not in entry:
            raise InputError(path, f"positions_2d[{video!r}] has no 'custom' entry")
        if video not in videos:
            raise InputError(path, f"video {video!r} has no resolution in metadata['video_metadata']")
        try:
            size = np.array([float(videos[video]["w"]), float(videos[video]["h"])])
        except (KeyError, TypeError, ValueError):
            raise InputError(path, f"metadata['video_metadata'][{video!r}] must be {{'w': width, 'h': height}}")
        if not (np.isfinite(size).all() and (size > 0).all()):
            raise InputError(path, f"video {video!r} has a bad resolution {size.tolist()}")
        views = entry["custom"]
        if not isinstance(views, (list, tuple)) or not views:
            raise InputError(path, f"positions_2d[{video!r}]['custom'] must be a non-empty list of arrays")
        for index, keypoints in enumerate(views):
            label = f"positions_2d[{video!r}]['custom'][{index}]"
            joints_2d, conf, count = clean_keypoints(path, label, keypoints, None, layout, max_gap, size)
            repaired += count
            names.append(str(video) if len(views) == 1 else f"{video}/{index}")
            sequences.append({"joints_2d": joints_2d, "confidence": conf})
            cameras.append((default_intrinsics(size), size, np.eye(3), np.zeros(3)))
    return _build(path, names, None, sequences, cameras, [rate] * len(names), "vp3d-custom",
                  {"layout": layout, "interpolated_keypoints": repaired, "extrinsics": "unknown (identity)"})
