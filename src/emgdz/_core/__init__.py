"""The lower floor: mechanics every layer of emgdz may use and that use no other layer.

Atomic file I/O and locks (:mod:`~emgdz._core.io`), project errors
(:mod:`~emgdz._core.errors`), argument validation (:mod:`~emgdz._core.validation`),
optional extras (:mod:`~emgdz._core.extras`), the numba helpers
(:mod:`~emgdz._core.jit`) and the compiled filter (:mod:`~emgdz._core.sosfilt`), worker
pools (:mod:`~emgdz._core.workers`), content digests (:mod:`~emgdz._core.digest`), YAML
configs into frozen dataclasses (:mod:`~emgdz._core.yamlcfg`) and the estimator base
(:mod:`~emgdz._core.estimator`). Nothing here imports another emgdz package
(``docs/architecture.md``; checked by the import contract in ``pyproject.toml``).
"""
