"""``esp report``: comparison figures (PNG) and an HTML page, from the results store only."""
