"""Sphinx configuration of the API reference (built by tests/test_api_reference.py with
warnings as errors: ``python -m sphinx -W -b html docs/api OUT``)."""

project = "tltcheck"
extensions = ["sphinx.ext.autodoc", "numpydoc"]
# numpydoc renders the Parameters/Returns/Examples sections; the class members are listed by
# the :members: of each page, not again by numpydoc (which would want autosummary stubs)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc sections say the types
exclude_patterns = ["_build"]
html_theme = "basic"
