"""What the playground can do, each a set of functions of the state (no drawing, no frames).

* :mod:`~app.features.scenes` — presets and scene files -> a state, and back.
* :mod:`~app.features.model_edit` — editing the robot (link lengths, joint kinds, limits).
* :mod:`~app.features.race` — every solver from the same start, and its playback.
* :mod:`~app.features.timeline` — a target trajectory solved per frame.
* :mod:`~app.features.user_solver` — bring-your-own solver files, run in a worker.
* :mod:`~app.features.formulas` — the lecture's formulas with today's numbers.
* :mod:`~app.features.lesson_format`, :mod:`~app.features.lesson` — lesson files, and
  applying a lesson's steps and scripted motions.

The update step (:mod:`app.loop.update`) calls these for the actions it applies; a feature never
calls the update step back (a lesson step does what the update step would, by these functions).

May import: :mod:`app.base` and each other (no circles), :mod:`ikcore`; no GL, no ImGui.
"""
