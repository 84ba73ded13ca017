"""Videos of gaits: MuJoCo's offscreen renderer on our MJCF asset, markers, tiling, MP4 / GIF writing.

Layer: above env (it reads the env's robot layout), below the play command. Import warp_quad.render.gl_backend
before anything imports mujoco: MuJoCo picks its OpenGL backend (EGL, OSMesa) once, at import.
"""
