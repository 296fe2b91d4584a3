"""Speed against accuracy (`pgamr bench`): a fixed matrix of runs of our solver and of peer codes on the same
problems, each case in its own process, scored by the same exact solutions and metrics; Pareto charts and the
headline figures. `profile.py` attributes a step's time to the sub-steps of the method.

Modules: `cases` (the matrix), `worker` (one case, one process), `peers` (pyro2, jf1uids, astronomix), `reference` (our
metrics on others' fields), `pareto` (equal-error comparisons), `charts`, `suite` (the command), `profile`.
Not imported by the solver; the peers are optional (`pip install -e ".[bench]"`).
"""
