"""Building blocks of :mod:`slapsig.cwt`: the Morlet wavelet and its
constants (:mod:`~slapsig.wavelets.morlet`), the block-wise FFT engine
(:mod:`~slapsig.wavelets.engine`) and significance tests against an AR(1)
background (:mod:`~slapsig.wavelets.significance`).  Use :mod:`slapsig.cwt`."""
