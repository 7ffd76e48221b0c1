# rosdep rules for the Python dependencies of admt_ros that ros/rosdistro's
# rosdep/python.yaml does not define (checked against rosdistro commit 000730d):
#   mcap, zstandard, lz4: no key at all;
#   numba: python3-numba resolves on Ubuntu noble (the platform of Jazzy) and Debian too,
#          but to the distribution's numba (0.56 on Debian bookworm), older than the numba
#          admt_ros is tested with and whose kernels it compiles (0.68, requirements.txt):
#          the -pip key installs that one;
#   dask, distributed (admt-ros sweep --scheduler): pinned to the same version, which
#          distro packages do not guarantee; installed with pip.
#   foxglove-sdk (the live view, foxglove_server): no key; PyPI wheels only.
# The versions admt_ros is tested with are pinned in requirements.txt.
# Use (docs/install.md):
#   echo "yaml file://$PWD/rosdep/admt_ros.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-admt-ros.list
#   rosdep update && rosdep install --from-paths . --ignore-src -y
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  fedora:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-zstandard-pip:
  debian:
    pip:
      packages: [zstandard]
  fedora:
    pip:
      packages: [zstandard]
  ubuntu:
    pip:
      packages: [zstandard]
python3-lz4-pip:
  debian:
    pip:
      packages: [lz4]
  fedora:
    pip:
      packages: [lz4]
  ubuntu:
    pip:
      packages: [lz4]
python3-dask-pip:
  debian:
    pip:
      packages: [dask]
  fedora:
    pip:
      packages: [dask]
  ubuntu:
    pip:
      packages: [dask]
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  fedora:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  fedora:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
