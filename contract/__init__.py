"""The contract between perception and control, and the conventions every package shares.

- :mod:`contract.percept`: the :class:`~contract.percept.Percept` a perceiver produces and a
  controller reads, with its JSON form;
- :mod:`contract.protocols`: the :class:`~contract.protocols.Perceiver` and
  :class:`~contract.protocols.Controller` protocols a trial's vehicles plug in;
- :mod:`contract.checks`: the one set of parameter checks (finite, positive, in range);
- :mod:`contract.angles`: the one angle-wrapping convention;
- :mod:`contract.files`: outputs written atomically (temporary name, then rename).

This package imports nothing else of loomlab.
"""
