"""Evaluations of the catching system: the paper's scenarios and its Table I (:mod:`.table1`)."""
