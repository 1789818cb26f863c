#!/usr/bin/env bash
# Run here (a machine with package-registry access), from the repo root, before a GPU session whose
# machine is offline and has Python 3.12 with jax/flax/optax/chex/orbax preinstalled:
#   .whl/  the wheels it still lacks, at the versions pyproject.toml pins for mujoco/mujoco-mjx (3.17.0),
#          brax (0.14.2) and gymnasium (1.4.0, the standard physics preset and Gymnasium evaluation), with their small pure-Python deps (../shared/gpu/fetch_wheels.sh pins a
#          mujoco 4.x, which does not match mujoco-mjx 3.17.0);
#   .gl/   the driver-side EGL/GL loader debs (libglvnd), so that MuJoCo renders policy.png with EGL.
# Keep both out of git: printf '/.whl/\n/.gl/\n' >> .git/info/exclude. Carry them to the device with
# the run (carry: [".whl", ".gl"]) and source experiments/gpu/device_setup.sh there first.
set -euo pipefail
mkdir -p .whl .gl
for p in brax==0.14.2 mujoco==3.17.0 mujoco-mjx==3.17.0 glfw pyopengl trimesh tensorboardx ml-collections \
         jaxopt flask flask-cors blinker itsdangerous tyro docstring-parser typeguard shtab \
         gymnasium==1.4.0 farama-notifications cloudpickle imageio; do
  python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
      --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
      --platform manylinux2014_x86_64 -d .whl "$p"
done
lists=$(mktemp -d); mkdir -p "$lists/partial"
apt_opts=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 "-oDir::State::Lists=$lists")
apt-get "${apt_opts[@]}" update -qq
(cd .gl && apt-get "${apt_opts[@]}" download libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2)
ls .whl | wc -l | xargs echo "wheels in .whl:"; ls .gl
