"""What `python -m warp_quad.play` does: roll a policy out (Newton, or plain MuJoCo for the sim-to-sim check),
keep the kinematic trajectory, and render it to a video.

Layer: above eval (policies), render (frames) and sim2sim (the MuJoCo engine); below the play command.
"""
