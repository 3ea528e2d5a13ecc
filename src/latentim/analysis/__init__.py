"""Chapter 8's analysis: experiment records -> statistics, figures, tables and the HTML report.

``records`` loads and validates experiment folders, ``statistics`` holds the tests of
Sections 8.2-8.4, ``smoothing`` the alpha = 16 window, ``ch8_tables`` / ``ch8_figures``
one pure function per thesis table / figure, and ``report`` writes them to a folder.
"""
