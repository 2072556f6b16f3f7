"""Load a URDF arm into a :class:`~visforce.spatial.arm.SpatialArm` (no download, no meshes).

Shipped arms (from the example-robot-data package, found on ``sys.path`` under
``cmeel.prefix/share/example-robot-data/robots``):

========  ======================================  ==========================  ===============
name      URDF                                    flange (default)            locked joints
========  ======================================  ==========================  ===============
"panda"   panda_description/urdf/panda.urdf       ``panda_link8`` (0.107 m    both fingers
                                                  along joint 7's z axis)     (at 0 m)
"ur5"     ur_description/urdf/ur5_robot.urdf      ``tool0`` (z out of the     none
                                                  flange, ROS-I convention)
========  ======================================  ==========================  ===============

On the Panda, ``panda_hand`` is ``panda_link8`` rotated -45 deg about z; on the UR5, ``ee_link``
has the same origin as ``tool0`` with x (not z) out of the flange. Either can be named as
``flange``. Locked joints are merged into their parent body by ``buildReducedModel`` (the Panda's
fingers: body 7 goes from 1.4655 to 1.4955 kg), so nominal parameters come from the reduced model.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from visforce.spatial.arm import TOOL_FRAME, SpatialArm

_ROBOTS_SUBDIR = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"

#: name -> (URDF path relative to the robots folder, default flange, default locked joints)
SHIPPED = {
    "panda": (
        "panda_description/urdf/panda.urdf",
        "panda_link8",
        ("panda_finger_joint1", "panda_finger_joint2"),
    ),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", ()),
}


def robots_dir() -> Path:
    """The example-robot-data ``robots`` folder (raises FileNotFoundError if not installed)."""
    candidates = [Path(p) / _ROBOTS_SUBDIR for p in sys.path if p]
    # pinocchio itself lives under cmeel.prefix/lib/pythonX.Y/site-packages/pinocchio
    for parent in Path(pin.__file__).resolve().parents:
        if parent.name == "cmeel.prefix":
            candidates.append(parent / "share" / "example-robot-data" / "robots")
    for c in candidates:
        if c.is_dir():
            return c
    raise FileNotFoundError(
        "example-robot-data robots folder not found (looked for "
        f"{_ROBOTS_SUBDIR} on sys.path); install example-robot-data>=6"
    )


def resolve_urdf(name_or_path) -> tuple[str, Path, str | None, tuple[str, ...]]:
    """(name, URDF path, default flange or None, default locked joints) for a name or path."""
    key = str(name_or_path)
    if key.lower() in SHIPPED:
        rel, flange, lock = SHIPPED[key.lower()]
        path = robots_dir() / rel
        if not path.is_file():
            raise FileNotFoundError(f"shipped URDF for {key!r} missing: {path}")
        return key.lower(), path, flange, lock
    path = Path(key).expanduser()
    if not path.is_file():
        raise FileNotFoundError(
            f"name_or_path={key!r}: not a file and not one of the shipped arms {sorted(SHIPPED)}"
        )
    return str(path), path, None, ()


def _vector(value, length, argname):
    a = np.asarray(value, dtype=float)
    if a.shape != (length,) or not np.all(np.isfinite(a)):
        raise ValueError(
            f"{argname} must be {length} finite numbers, got shape {a.shape}: {value!r}"
        )
    return a


def _inertia_matrix(value, argname):
    a = np.asarray(value, dtype=float)
    if a.shape == (6,):  # (Ixx, Ixy, Iyy, Ixz, Iyz, Izz), Pinocchio's order
        xx, xy, yy, xz, yz, zz = a
        a = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if a.shape != (3, 3) or not np.all(np.isfinite(a)) or not np.allclose(a, a.T, atol=1e-12):
        raise ValueError(
            f"{argname} must be a symmetric 3x3 matrix or 6 numbers (Ixx, Ixy, Iyy, Ixz, Iyz, "
            f"Izz) in kg m^2, got {value!r}"
        )
    if np.linalg.eigvalsh(a).min() < -1e-12:
        raise ValueError(
            f"{argname} must be positive semi-definite, got eigenvalues {np.linalg.eigvalsh(a)}"
        )
    return a


def load_arm(
    name_or_path,
    tool_offset=(0.0, 0.0, 0.0),
    tool_mass=0.0,
    tool_com=None,
    tool_inertia=None,
    flange=None,
    lock=None,
    damping=None,
    gravity=9.81,
) -> SpatialArm:
    """Build the truth arm from a URDF.

    Parameters
    ----------
    name_or_path : str or Path
        "panda", "ur5" (shipped URDFs) or the path of any URDF with revolute joints.
    tool_offset : sequence of 3 floats
        Tool point in the flange frame, m. A frame named ``"visforce_tool"`` is added there.
    tool_mass : float
        Mass of a grasped tool, kg, added to the last body of the truth (``arm.model``) but not
        to ``arm.nominal``. 0: no tool.
    tool_com : sequence of 3 floats, optional
        The tool's centre of mass in the flange frame, m (default: ``tool_offset / 2``, a shaft
        from the flange to the tip).
    tool_inertia : (3, 3) or 6 floats, optional
        The tool's rotational inertia about its centre of mass, flange axes, kg m^2 (default 0:
        a point mass).
    flange : str, optional
        Frame the tool is attached to (default: ``panda_link8`` / ``tool0``; required for other
        URDFs).
    lock : sequence of joint names or dict name -> value, optional
        Joints to lock (default: the Panda's fingers at 0 m; none for other arms). A sequence
        locks at the neutral configuration.
    damping : float or sequence of n floats, optional
        Joint viscous friction, N m s/rad (default: the URDF's ``<dynamics damping>`` values,
        0.003 on the Panda, 0 on the UR5).
    gravity : float
        Gravity magnitude along world -z, m/s^2 (0: none).

    Raises
    ------
    FileNotFoundError
        URDF missing.
    ValueError
        Unknown frame or joint, a vector of the wrong length, a non-revolute free joint.
    """
    name, path, default_flange, default_lock = resolve_urdf(name_or_path)
    full = pin.buildModelFromUrdf(str(path))

    lock = default_lock if lock is None else lock
    q_lock = pin.neutral(full)
    lock_names = list(lock.keys()) if isinstance(lock, dict) else list(lock)
    ids = []
    for jn in lock_names:
        if not full.existJointName(jn):
            raise ValueError(f"lock: unknown joint {jn!r}; joints are {list(full.names)[1:]}")
        jid = full.getJointId(jn)
        ids.append(jid)
        if isinstance(lock, dict):
            q_lock[full.joints[jid].idx_q] = float(lock[jn])
    model = pin.buildReducedModel(full, ids, q_lock) if ids else full
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity)]), np.zeros(3))

    for j in range(1, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise ValueError(
                f"joint {model.names[j]!r} ({model.joints[j].shortname()}) is not 1-dof; lock it "
                f"with lock=[...]"
            )

    flange = default_flange if flange is None else flange
    if flange is None:
        raise ValueError(f"flange: required for {name!r}; frames are {_body_frames(model)}")
    if not model.existFrame(flange):
        raise ValueError(f"flange: unknown frame {flange!r}; frames are {_body_frames(model)}")

    offset = _vector(tool_offset, 3, "tool_offset")
    fid = model.getFrameId(flange)
    fr = model.frames[fid]
    tool_pl = fr.placement * pin.SE3(np.eye(3), offset)
    tool_frame = pin.Frame(TOOL_FRAME, fr.parentJoint, fid, tool_pl, pin.FrameType.OP_FRAME)
    model.addFrame(tool_frame, False)
    nominal = model.copy()

    tool_mass = float(tool_mass)
    if not np.isfinite(tool_mass) or tool_mass < 0:
        raise ValueError(f"tool_mass must be >= 0 kg, got {tool_mass!r}")
    if tool_mass > 0:
        com = offset / 2 if tool_com is None else _vector(tool_com, 3, "tool_com")
        Ic = (
            np.zeros((3, 3))
            if tool_inertia is None
            else _inertia_matrix(tool_inertia, "tool_inertia")
        )
        tool_in_joint = fr.placement.act(pin.Inertia(tool_mass, com, Ic))
        j = fr.parentJoint
        model.inertias[j] = model.inertias[j] + tool_in_joint

    n = model.nv
    if damping is None:
        damp = np.array(model.damping, dtype=float)
    elif np.ndim(damping) == 0:
        damp = np.full(n, float(damping))
    else:
        damp = _vector(damping, n, "damping")
    if np.any(damp < 0):
        raise ValueError(f"damping must be >= 0 N m s/rad, got {damp}")

    return SpatialArm(
        name=name,
        urdf=str(path),
        model=model,
        nominal=nominal,
        flange=flange,
        tool_offset=offset,
        tool_mass=tool_mass,
        damping=damp,
    )


def _body_frames(model):
    """Names of the link (body) frames, the allowed values of ``flange``."""
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY]
