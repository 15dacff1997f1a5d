"""The designer in the browser (``strongarm serve``; the ``[serve]`` extra).

:mod:`.panels` computes what the page shows with the CLI's own analyses,
:mod:`.worker` runs heavy panels in processes a newer request cancels,
:mod:`.app` is the FastAPI application, :mod:`.cli` the command.
The page itself is static (``static/``: plain HTML and JavaScript, no build
step, uPlot vendored with its licence), so it works offline.
"""
