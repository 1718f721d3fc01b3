"""Parameter sweeps and Monte Carlo over the in-process closed loop, run on Dask.

A sweep file names a base scenario (the layered parameter files every tool uses) and the
factors to vary; each point is one closed-loop run judged by :func:`.verdict.judge`, or
refused by the planner before it runs. The file (``config/sweeps/*.yaml``)::

    sweep:
      name: target_uncertainty          # default: the file's stem
      base:
        family: recommended             # paper | recommended
        case: case1                     # case1 | case2 | impact
        sensor: realistic               # ideal | realistic
        files: []                       # more parameter files, layered last (paths: from here)
        parameters: {}                  # fixed overrides, routed like factors
      duration: 35.0                    # seconds after contact, per point
      seed: 1                           # Monte Carlo draws and each sample's sensor-noise seed
      verdict: {window: 10.0}           # VerdictBands overrides
      grid:
        mode: cross                     # cross (every combination) | one_at_a_time
        factors:
          target.mass: {values: [10.0, 140.0, 2000.0], scale_with: [target.inertia]}
          target.grasp_offset[2]: {linspace: [0.25, 1.0, 4]}     # or geomspace
          family: [paper, recommended]
      monte_carlo:
        samples: 40
        factors:
          target.mass: {distribution: log_uniform, low: 10.0, high: 2000.0}
          grasp.tumble_axis: {distribution: direction}           # uniform on the sphere
          grasp.tumble_rate: {distribution: normal, mean: 0.02, std: 0.005}

A factor is any parameter of the simulator's or the controller's table, set in every node
whose table has it (``control_period`` and ``grasp.*`` in both, as ``/**`` does), or in one
node only with its name as prefix (``impedance_controller/planner.duration``); ``name[i]``
sets one element of a list parameter; ``family``, ``case`` and ``sensor`` choose the
scenario. ``scale_with`` multiplies other parameters by the factor's value over its base
value (a target's inertia with its mass). ``direction`` draws a unit vector and keeps the
base vector's length. With both a grid and Monte Carlo, every grid point is crossed with
every draw. Grid points of one draw share the sensor-noise seed (common random numbers), so
a grid compares the laws or the targets under the same noise.

Everything is checked before anything runs: an unknown name, a bad value or a point whose
parameters a node would refuse raises :class:`SweepError` naming it.
"""
