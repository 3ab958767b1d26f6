"""``handservo bench``: one module a section (tracking, robustness, servo, render, trials, live), run by
:mod:`.runner`."""
