"""The numbers and claims of thesis Chapter 5 (Sections 5.3-5.4), copied from the text.

Figures 5.1-5.5 of the thesis are lost (only their captions survive), so every value
here is from the prose; where a figure shows something the text does not state, it is
not here.
"""

from __future__ import annotations

# Section 5.3.2: the experiment parameters (config key -> thesis value).
PARAMETERS: dict[str, float | int] = {
    "n_iterations": 5000,  # "The system is trained with 5000 iterations"
    "split_threshold": 1000,  # "when a region collects 1000 exemplars, it is split"
    "epsilon": 0.3,
    "theta": 30,
    "tau": 5,
    "n_cut_values": 10,  # "10 different split locations"
    "n_candidates": 100,  # 5.2.5 / 5.3.1: "N = 100"
    "n_test_sets": 10,  # 5.4.3: "10 different test sets, each of them including 2000"
    "test_set_size": 2000,
}
# The thesis does not say how many runs Figure 5.5 averages.
N_RUNS: int | None = None

# Section 5.3: the frequency bands of f ([0, 0.33) reverse, [0.33, 0.66) cancel, [0.66, 1) keep).
FREQUENCY_THRESHOLDS: tuple[float, float] = (0.33, 0.66)

# Section 5.4.1, Figure 5.2(b): the first two cuts of a representative PE-IAC tree.
FIG5_2B_CUTS: tuple[tuple[str, float], tuple[str, float]] = (("x", 0.805), ("y", 1.147))
# "a value close to the boundary (1.0) that separates A1 and A2"
A1_A2_BORDER = 1.0

# Section 5.4.1: "after the 10000 iteration phase, this parameter has still not been
# discovered in V-IAC".
V_IAC_NO_F_AFTER = 10000

# The sentences each Chapter 5 claim of the report rests on.
QUOTES: dict[str, str] = {
    "no_split": "there is no difference in performance between the two systems in the "
    "training set with 1000 training exemplars, because the first split had not yet "
    "occurred (5.4.3)",
    "pe_better": "After training the system with 2000 exemplars, the gap between the "
    "performances of the methods becomes more apparent (5.4.3); the proposed method "
    "performs better than the existing method (5.5)",
    "pe_cuts_f": "the following splits are based on the f parameter, i.e., the system "
    "represents the effects of the f action parameter qualitatively (5.4.1, Fig. 5.2(a))",
    "f_cuts_at_thresholds": "the system was successful in terms of splitting the region by "
    "f parameter from the points which make a difference (5.4.1); f bands [0, 0.33), "
    "[0.33, 0.66), [0.66, 1) (5.3)",
    "v_no_f": "there were no trees formed by this method using f parameter as a cutting "
    "dimension (5.4.1)",
    "v_no_f_10000": "after the 10000 iteration phase, this parameter has still not been "
    "discovered in V-IAC (5.4.1)",
    "border_cuts": "the first split occurred at x = 0.805 ... close to the boundary (1.0) "
    "that separates A1 and A2. Next, the 3rd region is split by y = 1.147, which defines "
    "the other border between A1 and A3 (5.4.1, Fig. 5.2(b))",
    "a3_error_high": "the error rate of region 5 remains the same (and high) as it "
    "corresponds to A3 that is completely random (5.4.2, Fig. 5.4(a))",
    "v_mixes_a3": "with V-IAC, while error drops in some regions, it remains the same in "
    "other regions since those regions include parts from unlearnable A3 (5.4.2)",
    "frequency_preference": "our method prefers using specific sound frequencies as time "
    "passes. However, such distinction in V-IAC is not discovered within 5000 iterations "
    "(5.4.1, Fig. 5.3)",
}
