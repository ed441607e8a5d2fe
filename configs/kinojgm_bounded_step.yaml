# KinoJGM with a bounded control step and no threads: the kinojgm preset with a
# planning latency of 4 control periods (0.2 s). The Pipeline then spreads each
# planning cycle over the steps before it takes effect (each depth scan in a step of
# its own, then the choice of G', then the rest of the replan), so no step pays for
# the map and the planning together. The flight is the one replan_thread: true gives
# at this latency, bit for bit. Measured on the 100 Table II KinoJGM flights
# (docs/BENCHMARKS.md, "Bounded step"): 97 % success against the preset's 95 %,
# tracking error 0.029 / 0.029 m against 0.027 / 0.028 m, no flight more than 0.39 m
# off its reference. A blocked route is seen 0.2 s later, so there are about twice
# the preset's rescues, escapes and brakes; each emergency route is planned from the
# state measured when its cycle takes effect, in that step, and the plan after it
# starts on it one latency ahead. On the demo flight (seed 1) the step CPU p99 is
# 5.5-5.6 ms (the preset's 5.9 ms). Those figures predate the preset's unweighted
# Kino-JSS heuristic ("The heuristic weight"); since then seeds 1..20 in both winds
# succeed 40 of 40 with this file (38 before).
preset: kinojgm
local:
  latency: 0.2
