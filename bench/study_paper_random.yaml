# The benchmark study: 100 scenarios of the paper's family x 3 seeds, the default trainer
# (stopping at 99 % of the optimum, or after 300 s) against the exact DP optimum.
# Run it with bench/bench_study.py --workers 1 and --workers 2 (see docs/benchmarks.md).
families: [{name: paper_random, count: 100}]
methods: [optimal, {train: {time_limit_s: 300, stop_ratio: 0.99}}]
seeds: [0, 1, 2]
