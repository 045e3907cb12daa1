"""The site's page generators, imported by ``docs/gen_pages.py`` (and by the tests): pure
functions from the code and the committed data to Markdown, nothing written."""
