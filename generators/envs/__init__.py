"""Interactive environments of the thesis's later benchmarks: `PushGrasp-v0` (Chapter 4, pushing for grasping:
generators.envs.push_grasp) and `Toss-v0` (Chapter 5, throwing: generators.envs.toss). They are found by id through
the entry-point group `shelftote.environments` (`shelftote.environments.make`), which also registers them with
Gymnasium; the evaluation tasks and trainers never import this package."""
