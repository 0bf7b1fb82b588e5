"""mjcyl: control of a rolling elliptical cylinder under a limited torque (MuJoCo + analytic)."""

from mjcyl import gl

gl.choose()  # before anything imports mujoco: it binds its GL backend at import

import gymnasium  # noqa: E402

from mjcyl.model import ContactOptions, Physics, load_model, load_spec, model_path  # noqa: E402
from mjcyl.tasks import TASKS  # noqa: E402

__version__ = "0.1.0"
ENV_ID = "mjcyl/EllipticCylinder-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="mjcyl.env:EllipticCylinderEnv",
        vector_entry_point="mjcyl.vectors:vector_env",  # make_vec(vectorization_mode="vector_entry_point")
    )

__all__ = ["ENV_ID", "TASKS", "ContactOptions", "Physics", "load_model", "load_spec", "model_path"]
