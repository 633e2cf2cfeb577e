"""rmms: kinematics of reconfigurable modular manipulators (Kelmar & Khosla).

The library in a nutshell::

    from rmms_cli import load_assembly, generate_dh, fk, modular_fk
    asm = load_assembly("configs/rmms_7dof.yaml")
    chain = asm.chain()                 # modular FK as constant segments
    dh = generate_dh(chain, asm.name)   # DH table + base and tool transforms
    T = fk(dh, q)                       # (N,) -> (4, 4), or (B, N) -> (B, 4, 4)

Submodules: ``se3`` (SE(3) helpers), ``transform_spec`` (transform notation),
``assembly`` (modules and the modular FK), ``loader`` (YAML files),
``dh_generation`` (the DH algorithm), ``dh_table`` (DH tables and A matrices),
``fk`` (forward kinematics).
"""

__version__ = "0.1.0"

from .assembly import Assembly, JointModule, LinkModule, ModularChain, Stage, modular_fk
from .dh_generation import generate_dh
from .dh_table import DHTable, to_modified
from .errors import RmmsInputError
from .fk import dh_frames, fk
from .loader import load_assembly, load_catalog

__all__ = [
    "Assembly",
    "DHTable",
    "JointModule",
    "LinkModule",
    "ModularChain",
    "RmmsInputError",
    "Stage",
    "dh_frames",
    "fk",
    "generate_dh",
    "load_assembly",
    "load_catalog",
    "modular_fk",
    "to_modified",
]
