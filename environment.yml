# Conda environment for t2mlab users. Kept consistent with pyproject.toml by
# tests/test_environment.py: a dependency or bound that differs fails the tests.
# CPU PyTorch; the package itself is installed editable through the pip section.
name: t2mlab
channels:
  - pytorch
  - conda-forge
dependencies:
  - python=3.11
  - pytorch>=2.4,<2.14
  - cpuonly
  - numpy>=1.26
  - scipy>=1.11
  - matplotlib>=3.8
  - tqdm>=4.66
  - pyvista>=0.43
  - scikit-image>=0.22
  - emcee>=3.1.6
  - imageio>=2.34
  - imageio-ffmpeg>=0.5
  - submitit>=1.5
  - jupyterlab>=4.0
  - ipykernel>=6.29
  - jupytext>=1.16
  - nbformat>=5.9
  - nbclient>=0.10
  - pip
  - pip:
      - trame-pyvista[jupyter]>=0.3
      - -e .[dev]
