"""The paper's experiments (Tables IV-VI, Figs. 5-7) as resumable runs.

`protocol` says how long and on which episodes (training, validation, test:
three seed streams that never meet); `methods` is the table of methods
(ours, Rahme et al., ARS-end, ARS-pos, the pure Bezier gait, and a hook for
more); `runs` trains the runs an experiment needs, skipping finished ones
and resuming unfinished ones; `measure` evaluates them on test episodes and
traces the feet; `paper` holds one function per experiment and the table
of them, `paper_numbers` the paper's own, `statistics` the pooling over
seeds; `figures`, `tables` and `writers` draw, print and write the results,
and `results_page` fills docs/results.md.

    python -m rat_suite.scripts.reproduce --experiment=table4 \\
        --workdir=runs/reproduce --protocol=short

docs/reproduce.md describes the protocol and the results/ layout.
"""
