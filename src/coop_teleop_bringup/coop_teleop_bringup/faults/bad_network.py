"""b. Bad network (``transport_bad_network``: 20 % bursty loss, 10 % duplication, 20-200 ms
reordering delay), on the ROS-free loop (:func:`coop_teleop_bringup.floor.run_floor`).

Checks: no release, no energy created, each direction receives (plus what the sender booked
back from acknowledgements) at most what was sent, the tanks do not starve (lowest level
>= 0.1 J), and duplicated or late energy packets arrive and are refused by both tanks.
"""

from __future__ import annotations

from coop_teleop_description.scenario import load_scenario

from .. import analysis
from .common import CASES, _row, recorded_floor


def bad_network_case(quick: bool = False) -> tuple[list[dict], dict]:
    name, full, short = CASES['bad_network']
    sc = load_scenario(name, short if quick else full)
    fl = recorded_floor(sc)
    tr = fl['truth']
    c = sc.channel.master_to_slave
    fault = (f'bad network {sc.duration_s:g} s (GE loss '
             f'{c.p_good_to_bad / (c.p_good_to_bad + c.p_bad_to_good):.0%}, dup {c.duplicate_p:.0%}, '
             f'{c.delay_s * 1e3:g}-{c.delay_max_s * 1e3:g} ms reorder), floor')
    rows = []
    min_dn = float(tr['dn'].min())
    rows.append(_row(fault, f'contact released: {tr["released"]} (min normal deformation {min_dn * 1e3:.2f} mm)',
                     'never released', (not tr['released']) and min_dn > 0.0, min_dn))
    p = analysis.passivity(fl['tank_master'], fl['tank_slave'])
    rows.append(_row(fault, f'max_created_J {p["max_created_J"]:.3g}', '<= 1e-9', p['max_created_J'] <= 1e-9,
                     p['max_created_J']))
    sent, recv, back = p['energy_sent_J'], p['energy_received_J'], p['energy_reclaimed_J']
    for src, dst in (('master', 'slave'), ('slave', 'master')):
        # what the peer acknowledged as lost (or refused as overtaken) went back to the sender
        rows.append(_row(fault, f'energy {src}->{dst}: received {recv[dst]:.4f} J + booked back {back[src]:.4f} J '
                                f'of {sent[src]:.4f} J sent', 'received + booked back <= sent',
                         recv[dst] + back[src] <= sent[src] + 1e-9, [recv[dst], back[src], sent[src]]))
    low = min(p['min_tank_level_J'].values())
    rows.append(_row(fault, f'lowest tank level {low:.3f} J (lost energy is booked back, the tanks do not starve)',
                     '>= 0.1 J', low >= 0.1, low))
    rej = fl['rejections']
    dup = {who: sum(v for k, v in r.items() if k in ('energy_REPLAYED', 'energy_STALE')) for who, r in rej.items()}
    rows.append(_row(fault, f'duplicated/late energy packets rejected: master {dup["master"]}, '
                     f'slave tank {dup["slave_tank"]}', '> 0 each (duplicates arrive and are refused)',
                     dup['master'] > 0 and dup['slave_tank'] > 0, dup))
    return rows, {'passivity': p, 'duration_s': sc.duration_s, 'rejections': rej,
                  'min_tank_level_J': p['min_tank_level_J']}
