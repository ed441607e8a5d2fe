# KinoJGM with a bounded control step and no threads: the kinojgm preset with a
# planning latency of 4 control periods (0.2 s). The Pipeline then spreads each
# planning cycle over the steps before it takes effect (each depth scan in a step of
# its own, then the choice of G', then the rest of the replan), so no step pays for
# the map and the planning together: on the demo flight (fly_forest --seed 1) the
# step's p99 is about 4.8 ms against 8.3 ms for the preset in the same run
# (docs/BENCHMARKS.md, "Bounded step"). The flight is the one replan_thread: true gives
# at this latency, bit for bit. The cost, measured on the 100 Table II KinoJGM flights:
# the same success (95 %), tracking error 0.035 m against 0.027 m. Known weakness (any
# latency > 0): an emergency brake, escape or rescue route starts from the state
# measured when its cycle began and takes effect 0.2 s later, so the reference steps
# back; flights with such events track at 0.043 m (median) instead of 0.029 m.
preset: kinojgm
local:
  latency: 0.2
