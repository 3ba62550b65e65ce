"""The operator's live page of a `fly` run: a map of the field, F(t), the cells, the vehicles
and the ground covered, a side panel per vehicle and the operator's commands, served to a
browser by `server.WebServer` (aiohttp) from the run's own event loop.

`state` builds the page's messages from the session (pure), `coverage` grows the covered
ground from the trajectory log, `feed` joins them to a run, `static/` is the page (vendored
Leaflet, no CDN). This module imports nothing heavy: `fly` names `WebError` without loading
aiohttp.
"""


class WebError(Exception):
    """The web server cannot listen where it was asked to (address in use, not ours, ...)."""
