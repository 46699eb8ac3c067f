"""``philc watch``: a live view of a run or a sweep in the browser (Bokeh server).

Install with ``pip install 'philc[watch]'``. :func:`serve` starts the server;
:mod:`philc.watch.feed` reads the directory (no Bokeh needed) and :mod:`philc.watch.pages`
draws it.
"""

from .feed import NotWatchableError, RunFeed, SweepFeed, open_feed

__all__ = ["NotWatchableError", "RunFeed", "SweepFeed", "open_feed"]
