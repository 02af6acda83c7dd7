"""The oracle: exact answers the method under test is judged against.

``game``       the automaton baseline: deterministic parity automaton × system → parity game
``checker``    exact closed-loop checking and replayable witnesses
``modelcheck`` model checking without control (universal ⊆ all-paths ⊆ existential)
``export``     PGSolver and HOA export of the game

It shares with :mod:`tltcheck.tlt` only the ground (system model, logic front
end, controller protocol, errors, records) and never imports it.
"""
