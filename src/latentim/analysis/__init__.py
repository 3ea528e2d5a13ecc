"""Chapter 8's analysis: experiment records -> statistics, figures, tables and the HTML report.

``record_reader`` loads and validates experiment folders, ``ch8_tables`` / ``ch8_figures``
one pure function per thesis table / figure, ``report`` (one module per section) computes
the report and writes it to a folder, ``sensitivity`` sets variants side by side.
"""
