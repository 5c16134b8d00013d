"""Raster pictures of worlds, maps, sensors and drives (Pillow only)."""

from explorl.viz.render import draw_robot, draw_scan, render_grid, render_world, save_gif

__all__ = ["draw_robot", "draw_scan", "render_grid", "render_world", "save_gif"]
