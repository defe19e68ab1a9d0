#!/usr/bin/python3
"""Makes tests/fixtures/model/: a tiny TreeMeshGPT in the reference layout with random
weights, saved as the reference saves checkpoints (torch.save of {'model': state_dict, ...}),
plus an input (points, vertices, training sequence) and the outputs it must give (loss parts,
logits at some positions). Written from the spec (section 4, 5), independently of the C++.

Run with Debian's python3-torch (1.13):  /usr/bin/python3 scripts/make_model_fixtures.py
"""
import json
import math
import os

import torch
import torch.nn as nn
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "fixtures", "model")
GOLDEN = os.path.join(HERE, "..", "..", "shared", "golden", "official_sequence_nut.json")
if not os.path.exists(GOLDEN):
    GOLDEN = "/work/shared/golden/official_sequence_nut.json"

CFG = dict(width=64, depth=2, heads=2, head_dim=64, point_width=32, latent_queries=32,
           latent_dim=16, input_points=256, quant_bits=7, max_seq_len=30000)


class UnitGammaNorm(nn.Module):
    """LayerNorm without affine terms, times (gamma + 1)."""
    def __init__(self, d):
        super().__init__()
        self.gamma = nn.Parameter(torch.zeros(d))

    def forward(self, x):
        return F.layer_norm(x, (x.shape[-1],), eps=1e-5) * (self.gamma + 1)


class Holder(nn.Module):
    """Registers children under given names (numeric names reproduce ModuleList keys)."""
    def __init__(self, **children):
        super().__init__()
        for k, v in children.items():
            self.add_module(k, v)


class PointFeatures(nn.Module):
    def __init__(self, out_dim):
        super().__init__()
        freqs = (2.0 ** torch.arange(8)).float() * math.pi
        basis = torch.zeros(3, 24)
        for axis in range(3):
            basis[axis, axis * 8:(axis + 1) * 8] = freqs
        self.register_buffer("basis", basis)
        self.mlp = nn.Linear(51, out_dim)

    def forward(self, p):
        proj = p @ self.basis
        return self.mlp(torch.cat([proj.sin(), proj.cos(), p], -1))


class Encoder(nn.Module):
    def __init__(self, c):
        super().__init__()
        C = c["point_width"]
        self.point_embed = PointFeatures(C)
        self.Q = nn.Parameter(torch.randn(c["latent_queries"], C))
        attn = Holder(norm=nn.LayerNorm(C), norm_context=nn.LayerNorm(C),
                      fn=Holder(to_q=nn.Linear(C, C, bias=False), to_kv=nn.Linear(C, 2 * C, bias=False),
                                to_out=nn.Linear(C, C)))
        ff = Holder(norm=nn.LayerNorm(C), fn=Holder(net=Holder(**{"0": nn.Linear(C, 8 * C), "2": nn.Linear(4 * C, C)})))
        self.cross_attend_blocks = nn.ModuleList([attn, ff])
        self.to_latent = nn.Sequential(nn.LayerNorm(C), nn.Linear(C, c["latent_dim"]))
        self.C = C

    def forward(self, pts):
        ctx = self.point_embed(pts)
        q0 = self.Q.unsqueeze(0).expand(pts.shape[0], -1, -1)
        a, f = self.cross_attend_blocks
        q = a.fn.to_q(a.norm(q0))
        k, v = a.fn.to_kv(a.norm_context(ctx)).chunk(2, -1)
        w = torch.softmax(q @ k.transpose(1, 2) / math.sqrt(self.C), -1)
        x = q0 + a.fn.to_out(w @ v)
        hv, hg = f.fn.net._modules["0"](f.norm(x)).chunk(2, -1)
        x = x + f.fn.net._modules["2"](hv * F.gelu(hg))
        return self.to_latent(x)


class Tiny(nn.Module):
    def __init__(self, c):
        super().__init__()
        D, C, Q = c["width"], c["point_width"], 2 ** c["quant_bits"]
        I = c["heads"] * c["head_dim"]
        self.c = c
        self.sos_emb = nn.Parameter(torch.randn(D))
        self.fc_edges = nn.Linear(2 * C, D)
        self.sos_emb_2 = nn.Parameter(torch.randn(C))
        self.fc_edges_2 = nn.Linear(2 * C, D)
        layers = []
        for _ in range(c["depth"]):
            layers.append(Holder(**{"0": Holder(**{"0": UnitGammaNorm(D)}),
                                    "1": Holder(to_q=nn.Linear(D, I, bias=False), to_k=nn.Linear(D, I, bias=False),
                                                to_v=nn.Linear(D, I, bias=False), to_out=nn.Linear(I, D, bias=False))}))
            layers.append(Holder(**{"0": Holder(**{"0": UnitGammaNorm(D)}),
                                    "1": Holder(ff=Holder(**{"0": Holder(proj=nn.Linear(D, 8 * D)),
                                                             "2": nn.Linear(4 * D, D)}))}))
        self.decoder = Holder(layers=nn.ModuleList(layers), final_norm=UnitGammaNorm(D))
        mlp = lambda i, o: nn.Sequential(nn.Linear(i, D), nn.ReLU(), nn.Linear(D, D), nn.ReLU(), nn.Linear(D, o))
        self.head_coord1 = mlp(D, Q + 2)
        self.coord1_emb = nn.Embedding(Q, D)
        self.head_coord2 = mlp(2 * D, Q)
        self.coord2_emb = nn.Embedding(Q, D)
        self.head_coord3 = mlp(3 * D, Q)
        self.pc_encoder = Encoder(c)
        self.pc_adapter = nn.Linear(c["latent_dim"], D)
        # random non-zero norm gammas so that the (gamma + 1) rule is exercised
        with torch.no_grad():
            for m in self.modules():
                if isinstance(m, UnitGammaNorm):
                    m.gamma.normal_(0, 0.2)
                if isinstance(m, nn.LayerNorm):
                    m.weight.normal_(1, 0.2)
                    m.bias.normal_(0, 0.2)

    def decode(self, x, prefix):
        c = self.c
        T = x.shape[1]
        i = torch.arange(T)
        allowed = (i[None, :] <= i[:, None]) | (i[None, :] < prefix)
        for li in range(0, len(self.decoder.layers), 2):
            a = self.decoder.layers[li]
            norm, att = a._modules["0"]._modules["0"], a._modules["1"]
            h = norm(x)
            split = lambda t: t.view(t.shape[0], T, c["heads"], c["head_dim"]).transpose(1, 2)
            q, k, v = split(att.to_q(h)), split(att.to_k(h)), split(att.to_v(h))
            s = (q @ k.transpose(-1, -2)) / math.sqrt(c["head_dim"])
            s = s.masked_fill(~allowed, float("-inf"))
            o = (torch.softmax(s, -1) @ v).transpose(1, 2).reshape(x.shape[0], T, -1)
            x = x + att.to_out(o)
            f = self.decoder.layers[li + 1]
            norm, ff = f._modules["0"]._modules["0"], f._modules["1"].ff
            hv, hg = ff._modules["0"].proj(norm(x)).chunk(2, -1)
            x = x + ff._modules["2"](hv * F.gelu(hg))
        return self.decoder.final_norm(x)


def positional(N, D):
    pos = torch.arange(N, dtype=torch.float32).unsqueeze(1)
    div = torch.exp(torch.arange(0, D, 2, dtype=torch.float32) * (-math.log(10000.0) / D))
    pe = torch.zeros(N, D)
    pe[:, 0::2] = torch.sin(pos * div)
    pe[:, 1::2] = torch.cos(pos * div)
    return pe


def training_sequence(golden):
    """Spec section 3: decoder sequence, then the training cut (EOS after the last vertex)."""
    inputs, targets = [], []
    for comp in golden["components"]:
        a, b = comp["inputs"][0]
        inputs += [[-1, -1], [a, -1]]
        targets += [a, b]
        inputs += comp["inputs"]
        targets += comp["targets"]
    inputs.append([-1, -1])
    targets.append(-2)
    last = max(i for i, t in enumerate(targets) if t >= 0)
    inputs, targets = inputs[:last + 2], targets[:last + 2]
    targets[-1] = -2
    return inputs, targets


def main():
    torch.manual_seed(1234)
    c = CFG
    model = Tiny(c).eval()
    golden = json.load(open(GOLDEN))
    verts = torch.tensor(golden["vertices_q"], dtype=torch.long)  # [V, 3] (x, y, z)
    inputs, targets = training_sequence(golden)
    Q = 2 ** c["quant_bits"]
    deq = lambda q: q.float() * (1.0 / (Q - 1)) - 0.5
    # point cloud: jittered vertex positions (any cloud in [-0.5, 0.5] will do for parity)
    g = torch.Generator().manual_seed(7)
    idx = torch.randint(0, verts.shape[0], (c["input_points"],), generator=g)
    points = (deq(verts[idx]) + 0.003 * torch.randn(c["input_points"], 3, generator=g)).clamp(-0.5, 0.5)

    with torch.no_grad():
        N = len(targets)
        inp = torch.tensor(inputs, dtype=torch.long)
        tgt = torch.tensor(targets, dtype=torch.long)
        pe = model.pc_encoder.point_embed
        fu = pe(deq(verts[inp[:, 0].clamp(min=0)]))
        fv = pe(deq(verts[inp[:, 1].clamp(min=0)]))
        kind = (inp == -1).sum(-1)  # 2 SOS, 1 SOS2, 0 edge
        emb = model.fc_edges(torch.cat([fu, fv], -1))
        emb = torch.where((kind == 1)[:, None], model.fc_edges_2(torch.cat([fu, model.sos_emb_2.expand_as(fu)], -1)), emb)
        emb = torch.where((kind == 2)[:, None], model.sos_emb.expand_as(emb), emb)
        emb = emb + positional(N, c["width"])
        lat = model.pc_encoder(points.unsqueeze(0))
        l2 = (lat ** 2).sum(-1).mean()
        prefix = model.pc_adapter(lat)
        h = model.decode(torch.cat([prefix, emb.unsqueeze(0)], 1), prefix.shape[1])[0, prefix.shape[1]:]
        is_v = tgt >= 0
        gz = torch.where(is_v, verts[tgt.clamp(min=0), 2], torch.where(tgt == -1, torch.tensor(Q), torch.tensor(Q + 1)))
        fz = verts[tgt.clamp(min=0), 2].where(is_v, torch.tensor(Q - 1))
        fy = verts[tgt.clamp(min=0), 1].where(is_v, torch.tensor(Q - 1))
        lz = model.head_coord1(h)
        ly = model.head_coord2(torch.cat([h, model.coord1_emb(fz)], -1))
        lx = model.head_coord3(torch.cat([h, model.coord1_emb(fz), model.coord2_emb(fy)], -1))
        ce_z = F.cross_entropy(lz, gz)
        ce_y = F.cross_entropy(ly[is_v], verts[tgt[is_v], 1])
        ce_x = F.cross_entropy(lx[is_v], verts[tgt[is_v], 0])

    os.makedirs(OUT, exist_ok=True)
    sd = model.state_dict()
    torch.save({"model": sd, "step": 0, "note": "treemesh model fixture (random weights)"},
               os.path.join(OUT, "tiny_reference.pt"))
    probe = [0, 1, 2, 3, 10, 100, N // 2, N - 2, N - 1]
    expected = {
        "config": c,
        "num_keys": len(sd),
        "points": points.tolist(),
        "vertices_q": golden["vertices_q"],
        "inputs": inputs,
        "targets": targets,
        "loss": {"z": ce_z.item(), "y": ce_y.item(), "x": ce_x.item(), "ce": (ce_z + ce_y + ce_x).item(),
                 "latent_l2": l2.item(), "total": (ce_z + ce_y + ce_x + 0.001 * l2).item()},
        "probe_positions": probe,
        "logits_z": [lz[p].tolist() for p in probe],
        "logits_y": [ly[p].tolist() for p in probe],
        "logits_x": [lx[p].tolist() for p in probe],
    }
    with open(os.path.join(OUT, "tiny_expected.json"), "w") as f:
        json.dump(expected, f, separators=(",", ":"))
    print("keys", len(sd), "N", N, "loss", expected["loss"])


if __name__ == "__main__":
    main()
