# A few short runs (under a minute on a 2-core machine): the paper's controller and the
# improved one on two scenarios, in the perfect world and with an RTK localisation, 3 seeds.
name: quick
scenarios: [straight, curve]
controllers: [paper, improved]
realism: [ideal, rtk]
repeats: 3                # seeds 0, 1, 2 (the realism profile's noise)
duration: 30.0            # [s] simulated, per run (the scenarios are longer; no goal check then)
feasible_blends: true
thresholds: {max_path_error: 0.05, max_time_error: 0.5}   # [m], after the first 10 s
