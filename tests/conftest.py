import os

# Headless rendering everywhere (Mesa's EGL on a CPU).
os.environ.setdefault("MUJOCO_GL", "egl")
