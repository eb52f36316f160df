"""Readers (and the BIDS writer) for recording formats beyond the public layout.

Each reader needs the ``io`` extra (``pip install 'emgdz[io]'``) except OpenSim tables and
MATLAB v5 files, which need only numpy, pandas and scipy.
"""
