"""Reusable tools over benchmark results and episodes, each run as
`python -m apf_highway.tools.NAME --help`, each answering one question:

- `check_fast_road`: does the fast simulator drive exactly as highway-env's own?
- `collision_causes`: what happened in the seconds before each collision of a bench?
- `comfort_breaches`: when does each nuPlan comfort bound break in a bench's episodes?
- `comfort_failures`: which comfort bounds do a bench's episodes break?
- `compare_episodes`: do two benchmark runs drive the same episodes?
- `crossing_blocked`: why did a bench's route episodes not arrive?
- `exit_oracle`: could any driver take exit-v0's exit in its 18 s (the ceiling)?
- `held_by`: which cars hold a standing ego on its route, frame by frame?
- `lane_trace`: where does an episode's ego change lane?
- `offroad_frames`: at which frames is an episode's ego off highway-env's road?
- `overspeed`: how far over the lane's speed limit does each controller drive?
- `revision_effect`: what did a revision change, paired on the same episodes?
- `route_trace`: an episode on a route frame by frame, in the path's frame.
- `slow_steps`: where does the ego lose speed, and what keeps it from a better lane?
- `speed_projection`: how much of an episode's RMS jerk is the ego's own speed?

Each reads a bench folder or its episodes.csv, or reruns episodes by seed; bad input is one line
and exit 2, as in the CLI. experiments/README.md indexes them beside the timing scripts and
studies.
"""
