"""Synthetic satellite scenes (pure core; the Blender side is ``satsplat_addon.blender.synth``).

* Spacecraft: ``design`` (parts as plain data), ``families`` (named generator settings: the
  ``known`` training family, the ``unknown`` test family), ``sampler.sample_design(family, seed)``,
  ``layout`` (faces of a bus), ``meshing`` (polygon meshes of the shapes), ``materials``.
* Capture: ``cw`` (Clohessy-Wiltshire), ``orbits`` (ORION, circumnavigation, CW NMC, V-bar hop),
  ``capture`` (cameras of a trajectory), ``lighting``, ``render_settings``.
* Labels: ``silhouette`` (exact unoccluded silhouettes), ``labels`` (boxes from the index mask),
  ``frame_labels``, ``label_files`` (YOLO txt, COCO json, data.yaml), ``points`` (points3D).
* Output: ``scene_spec``, ``scene_builder.build_scene`` (the scene layout of docs/conventions.md),
  ``dataset.build_dataset`` (a YOLO dataset, split by design), ``options`` (CLI/operator
  options -> specs). Builders take a renderer factory (``render_api``); Blender provides one.
"""
