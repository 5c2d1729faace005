"""Writes the files of this folder that are not plain text one can type: binary, UTF-16, Latin-1, deeply nested
and oversized-chain files. The hand-written ones sit beside it. Run once; the outputs are committed.

    python tests/data/bad/make_corpus.py
"""
from pathlib import Path

HERE = Path(__file__).parent
GOOD = (HERE.parents[1] / ".." / "src" / "coopsym" / "models" / "data" / "thesis_arm.toml").resolve().read_text()

(HERE / "arm_binary.toml").write_bytes(b"\x7fELF\x02\x01\x01\x00" + bytes(range(256)) * 4)
(HERE / "arm_utf16.toml").write_bytes(GOOD.encode("utf-16"))
(HERE / "arm_latin1.toml").write_bytes(GOOD.replace("Arm 1", "Arm 1, Müller's").encode("latin-1"))
(HERE / "arm_deep_nesting.toml").write_text("[arm]\nname = \"deep\"\ngravity = " + "[" * 5000 + "]" * 5000 + "\n")
links = "".join(f'[[arm.links]]\nname = "l{k}"\njoint = {{ type = "revolute", axis = [0, 0, 1], xyz = [0.1, 0, 0] }}\n'
                f"mass = 1.0\ninertia = {{ izz = 0.01 }}\n\n" for k in range(250))
(HERE / "arm_250_links.toml").write_text(f'[arm]\nname = "long"\ngravity = [0.0, 0.0, 0.0]\n\n{links}')
def chain_of(n: int) -> str:
    return "".join(f'  <link name="l{k + 1}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
                   f'ixy="0" ixz="0" iyz="0"/></inertial></link>\n  <joint name="j{k + 1}" type="revolute"><parent '
                   f'link="l{k}"/><child link="l{k + 1}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
                   f'<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>\n' for k in range(n))


for n in (50, 250):  # 50: derived and checked in seconds; 250: above the stated limit
    (HERE / f"urdf_{n}_joints.urdf").write_text(f'<robot name="long">\n  <link name="l0"/>\n{chain_of(n)}</robot>\n')
