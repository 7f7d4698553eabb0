"""JSON in, markdown and PNG out: the figure's files and card (``report``), tables and CSV
files (``tables``), templates rendered from data (``prose``), every other card (``cards``),
studies (``study``) and learning curves (``curves``). Imports no torch, torchrl or SAPIEN
(``tests/test_layers.py``)."""
