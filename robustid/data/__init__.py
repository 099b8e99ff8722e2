"""Data: simulated plants, the DaISy records and user records.

* :mod:`.simulation` — the thesis plants and :func:`~robustid.data.simulation.simulate`;
* :mod:`.datasets` — the DaISy reader and downloader;
* :mod:`._record` — records from arrays / pandas with their sample time.
"""
