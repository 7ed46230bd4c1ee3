"""The state -> what the 3D view shows, as a :class:`~app.render.draw_list.SceneDrawList`.

* :mod:`~app.view.scene_view` — the robot (meshes or skeleton), targets, ghosts, frames, trails,
  the lecture overlay.
* :mod:`~app.view.overlays` — analysis overlays (solution sets, workspace, ellipsoids).
* :mod:`~app.view.framing` — fitting the camera to what is drawn.
* :mod:`~app.view.thumbnails` — the File › Robots gallery's pictures (drawn by the renderer).

May import: :mod:`app.render` (the draw list's types and, for thumbnails, the renderer),
:mod:`app.features`, :mod:`app.base`, :mod:`ikcore`; not the frame loop, hosts or UI.
"""
