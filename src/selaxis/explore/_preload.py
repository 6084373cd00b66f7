"""The forkserver's preload (:func:`selaxis.explore._warm.preload`): imported only there."""

from ._warm import preload

preload()
