# KinoJGM with a bounded control step and no threads: the kinojgm preset with a
# planning latency of 4 control periods (0.2 s). The Pipeline then spreads each
# planning cycle over the steps before it takes effect (each depth scan in a step of
# its own, then the choice of G', then the rest of the replan), so no step pays for
# the map and the planning together. The flight is the one replan_thread: true gives
# at this latency, bit for bit. Measured on the 100 Table II KinoJGM flights
# (docs/BENCHMARKS.md, "Bounded step"): the same success as the preset (95 %), step
# CPU p99 5.1 / 4.5 ms (median over flights) against 7.3 / 6.5 ms, tracking error
# 0.031 / 0.033 m against 0.027 / 0.028 m. The error comes from the emergencies (a
# blocked route is seen 0.2 s later: about twice the preset's rescues, escapes and
# brakes); each emergency route is planned from the state measured when its cycle
# takes effect, in that step (12-35 ms inline on the demo flight, seed 1, which has 5
# rescues and an escape at this latency: its p99 is 6.0-6.6 ms, the preset's 5.9 ms).
preset: kinojgm
local:
  latency: 0.2
