"""The body estimate's bias correction (hybridtrack.calibrate.correct_bias): written by
``python bench/bias_correction.py --population-takes all --write-table``; do not edit.

The mean log ratio estimate / true of the upper arm's and forearm's lengths over 44 renders (bench/bench_shape.py's builds) of the population skeleton's own actors
(CMU 09 and 35, HDM05 dg and tr: 35_01.amc, 09_06.amc, HDM_tr_jogLeftCircle4StepsRstart_014_120.amc, HDM_dg_jogLeftCircle4StepsRstart_010_120.amc; never a bench test actor), cylinder model, 7 cameras.
"""

N_TAKES = 44
#: body model -> dimension -> log(estimate / true), divided out of the estimate.
BIAS = {
    "cylinders": {"upper_arm": 0.04692, "forearm": 0.04479},
}
