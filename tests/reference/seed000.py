"""Published values of seed 000 (Muhammad et al. 2013), as cleaned up in
shared/reference/published-values.md. Magnitudes as printed; signs follow twipkit's
conventions (A(v,phi) and A(phi',phi') negative, A(phi',phi) positive, B(v) positive,
B(psi') -left/+right, B(phi') negative). Used only as comparison targets in tests and
reports -- never as output.
"""

import math

# Section III.2, eq. 10-11: (model, phi_i, phi_dot_i, |A(v,phi)|, |A(v,phi')|, |A(phi',phi)|,
# |A(phi',phi')|). Model 2 is not printed in the paper.
A_TABLE = [
    (1, 0.0, 0.0, 5.2045, 0.0, 26.6118, 0.0),
    (3, math.pi / 18, 0.0, 5.02, 0.0, 26.0643, 0.0),
    (4, math.pi / 18, 6.0, 5.02, 0.3069, 26.0643, 0.5358),
    (5, math.pi / 9, 0.0, 4.5114, 0.0, 24.5483, 0.0),
    (6, math.pi / 9, 6.0, 4.5114, 0.5784, 24.5483, 0.9632),
    (7, math.pi / 6, 0.0, 3.8001, 0.0, 22.4366, 0.0),
    (8, math.pi / 6, 6.0, 3.8001, 0.7929, 22.4366, 1.217),
    (9, 2 * math.pi / 9, 0.0, 3.011, 0.0, 20.0978, 0.0),
    (10, 2 * math.pi / 9, 6.0, 3.011, 0.9469, 20.0978, 1.2856),
    (11, 5 * math.pi / 18, 0.0, 2.2394, 0.0, 17.8138, 0.0),
    (12, 5 * math.pi / 18, 6.0, 2.2394, 1.0492, 17.8138, 1.1953),
    (13, math.pi / 3, 0.0, 1.5395, 0.0, 15.7435, 0.0),
    (14, math.pi / 3, 6.0, 1.5395, 1.1126, 15.7435, 0.986),
]

# Per-wheel input entries (|B(v)|, |B(psi')|, |B(phi')|) for the model pairs.
B_TABLE = {
    (1, 2): (1.0549, 2.7633, 2.4270),
    (3, 4): (1.0357, 2.6834, 2.3652),
    (5, 6): (0.9840, 2.4772, 2.1958),
    (7, 8): (0.9116, 2.2163, 1.9566),
    (9, 10): (0.8332, 1.9627, 1.6886),
    (11, 12): (0.7290, 1.7496, 1.6295),  # misprinted: the paper's own equations give ~0.759, 1.422
    (13, 14): (0.6949, 1.5876, 1.1732),
}

MISPRINTED_B = {(11, 12)}
