"""The test harness: it drives the method and the oracle and compares them.

``strategies`` Hypothesis strategies (and seeded draws) for systems, formulas, words, cases
``properties`` the soundness and exactness properties a case is checked against
``campaign``   property-based campaigns: configuration, cases, shrinking, workers, results
``corpus``     corpus files for differential comparisons
``compare``    differential comparison of the tree against the automaton baseline
``casestudy``  the paper's case studies (adaptive scenarios, realizations, exact verification)
``replay``     rebuilding a witness's controller from its description and replaying it
"""
