"""Render a Trajectory to an MP4 or GIF: one tracking view per world, tiled into a grid."""

from __future__ import annotations

from pathlib import Path

from warp_quad.playback.trajectory import Trajectory
from warp_quad.render.renderer import GaitRenderer, TrackingCamera
from warp_quad.render.scene import RenderScene
from warp_quad.render.tiles import tile, tile_size
from warp_quad.render.video_writer import video_writer


def render_video(
    trajectory: Trajectory, scene: RenderScene, out: str | Path, *, fps: float, width: int, height: int, on_frame=None
) -> int:
    """Write the video; returns the number of frames."""
    view_w, view_h = tile_size(width, height, trajectory.num_worlds)
    renderer = GaitRenderer(scene, view_w, view_h, penalised_legs=trajectory.penalised_legs)
    cameras = [TrackingCamera() for _ in range(trajectory.num_worlds)]
    states = trajectory.frame_states(fps)
    try:
        with video_writer(out, fps) as append:
            previous = -1
            for t in states:
                jumped = trajectory.reset[previous + 1 : t + 1].any(axis=0) if previous >= 0 else trajectory.reset[0]
                views = [
                    renderer.frame(
                        trajectory.qpos[t, k],
                        cameras[k],
                        com_target=trajectory.com_target[t, k],
                        foot_contact=trajectory.foot_contact[t, k],
                        failed_legs=None if trajectory.failed_legs is None else trajectory.failed_legs[t, k],
                        jump=bool(jumped[k]),
                    )
                    for k in range(trajectory.num_worlds)
                ]
                append(tile(views, width, height))
                previous = t
                if on_frame is not None:
                    on_frame()
    finally:
        renderer.close()
    return len(states)
