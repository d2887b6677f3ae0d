"""``rcpo-bench report``: tables with confidence intervals, figures and ``REPORT.md`` from a result set.

A result set is either a folder of run directories (aggregated first, `benchmark.aggregate`) or a folder that
already holds ``summary.csv`` and ``curves.csv`` (a committed reproduction), so a committed report can be
regenerated from its committed data alone. Everything written is a deterministic function of those tables: the
statistics are closed-form and figures carry no timestamps, so the same data gives the same bytes.

One module per job: `load` reads the result set, `tables` renders one table per task and limit (rows from
`benchmark.methods`), `paper` sets the paper's own numbers beside ours, `peers` sets OmniSafe's runs and published
numbers beside ours on the velocity tasks, `figures` draws the curves and the (constraint, return) plots, and
`assemble` writes them with the protocol and the paper's claims (checked by `benchmark.claims`) into
``REPORT.md``; `readme` (``make readme``) writes the README's results block from the committed reports.
"""

from benchmark.report.assemble import protocol, write_report
from benchmark.report.figures import axis_showing, figures
from benchmark.report.load import FRONTIER_POINTS, ResultSet, load, oracle_table, provenance
from benchmark.report.tables import DO_NOTHING_NOTE, FEW_SEEDS_NOTE, latex_tables, markdown_tables

__all__ = [
    "DO_NOTHING_NOTE",
    "FEW_SEEDS_NOTE",
    "FRONTIER_POINTS",
    "ResultSet",
    "axis_showing",
    "figures",
    "latex_tables",
    "load",
    "markdown_tables",
    "oracle_table",
    "protocol",
    "provenance",
    "write_report",
]
