"""Capture timor-python's forward kinematics of a few assemblies of IMPROV and geometric_primitive_modules, and
its self-collision verdicts for two IMPROV arms at random configurations.

Run in a throwaway environment with timor-python installed (never in the project's venv), from this folder:

    python -m venv /tmp/timorvenv && /tmp/timorvenv/bin/pip install timor-python==1.1.1
    /tmp/timorvenv/bin/python capture_timor_fk.py > timor_fk.json

timor downloads its JSON schemas and the list of CoBRA robots when it is imported; offline, put any JSON
object with a "$schema" key at <site-packages>/cache/schemata/{Module,Task,Pose,Solution}Schema.json
first (the module files are then not validated against the schema), and this script stubs the robot
list. The module files read are the ones of this folder (the same bytes as timor's own copies, checked by
SHA-256), with the mesh files of timor's installed copy of IMPROV.
"""

import hashlib
import importlib
import json
import sys
from pathlib import Path

cobra_robot = importlib.import_module("cobra.robot.robot")  # "import cobra.robot.robot as m" finds a shadowing name
cobra_robot.get_available_module_dbs = lambda: set()  # offline: no CoBRA robots to list

import numpy as np  # noqa: E402
import pinocchio  # noqa: E402
import timor  # noqa: E402
from timor.Module import ModuleAssembly, ModulesDB  # noqa: E402

HERE = Path(__file__).resolve().parent
SAMPLES = Path(timor.__file__).resolve().parent.parent / "timor_sample_robots"
ASSEMBLIES = {
    "improv_modules.json": [
        ["1", "21", "4", "22", "5", "23", "12"],
        ["1", "29", "14", "22", "15", "23", "101"],
        ["1", "21", "6", "22", "7", "29", "8", "23", "13"],
        ["1", "23", "16"],
    ],
    "geometric_primitive_modules.json": [
        ["base", "J2", "i_30", "J1", "l_15", "J2", "eef"],
        ["base", "J1", "J2", "l_45", "J2", "i_15", "eef"],
    ],
}
SHIPPED_AS = {"improv_modules.json": "IMPROV", "geometric_primitive_modules.json": "geometric_primitive_modules"}


#: The arms whose self-collision timor is asked about, and how many random configurations each.
COLLISION_ARMS = [["1", "21", "4", "22", "5", "23", "12"], ["1", "21", "6", "22", "7", "29", "8", "23", "13"]]
COLLISION_SAMPLES = 60


def self_collisions(db: ModulesDB) -> list[dict]:
    """timor's has_self_collision at random configurations (IMPROV's own ignore_collisions mode, rigid_via_joint)."""
    rng = np.random.default_rng(25)
    out = []
    for chain in COLLISION_ARMS:
        robot = ModuleAssembly.from_serial_modules(db, chain).to_pin_robot(ignore_collisions="rigid_via_joint")
        qs = rng.uniform(-2.9, 2.9, (COLLISION_SAMPLES, robot.dof))
        out.append({"file": "improv_modules.json", "modules": chain, "ignore_collisions": "rigid_via_joint",
                    "q": qs.tolist(), "collides": [bool(robot.has_self_collision(q)) for q in qs]})
    return out


def main() -> None:
    rng = np.random.default_rng(20261222)
    out = {"timor_version": timor.__version__, "pinocchio_version": pinocchio.__version__, "script": Path(__file__).name,
           "numpy_version": np.__version__, "files": {}, "assemblies": []}
    for name, chains in ASSEMBLIES.items():
        shipped = HERE / name
        original = SAMPLES / SHIPPED_AS[name] / "modules.json"
        digest = hashlib.sha256(shipped.read_bytes()).hexdigest()
        assert digest == hashlib.sha256(original.read_bytes()).hexdigest(), f"{name} differs from timor's {original}"
        out["files"][name] = digest
        db = ModulesDB.from_json_file(original)
        for chain in chains:
            robot = ModuleAssembly.from_serial_modules(db, chain).to_pin_robot()
            lo, hi = robot.joint_limits
            qs = [np.zeros(robot.dof)] + [rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi)) for _ in range(5)]
            poses = [robot.fk(q).homogeneous.tolist() for q in qs]
            out["assemblies"].append({"file": name, "modules": chain, "q": [q.tolist() for q in qs], "tcp": poses})
    out["self_collision"] = self_collisions(ModulesDB.from_json_file(SAMPLES / "IMPROV" / "modules.json"))
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
