"""The reports: Table I (`table1`), the studies' tables and charts (`studies`), and the
statistics behind their error bars (`stats`: mean ± std over seeds, the paired bootstrap).

They read the pipeline's JSON metrics and CSV predictions only: no torch, no Lightning.
"""
