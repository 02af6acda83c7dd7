"""Reports: the HTML/Markdown soundness report, JUnit XML and case-study figures."""
