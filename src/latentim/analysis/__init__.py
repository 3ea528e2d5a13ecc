"""Chapter 8's analysis: experiment records -> statistics, figures, tables and the HTML report.

``record_reader`` loads and validates experiment folders, ``ch8_tables`` / ``ch8_figures``
one pure function per thesis table / figure, and ``report`` writes them to a folder.
"""
