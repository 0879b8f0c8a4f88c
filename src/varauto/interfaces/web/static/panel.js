// The side panel's lists, updated in place: a row, a checkbox or a button the user is about
// to click stays the same element from frame to frame (only its text and state change).

const esc = (s) => String(s).replace(/[&<>"]/g,
  (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);

function setText(el, text) { if (el.textContent !== text) el.textContent = text; }

// ---------------------------------------------------------------- actions table
// One <tr> per admissible action of the decision point; rows are reused by position.
export function updateActions(body, f, send) {
  const rows = body.rows;
  while (rows.length > f.actions.length) body.deleteRow(-1);
  while (rows.length < f.actions.length) body.append(actionRow(send));
  f.actions.forEach((a, i) => fillActionRow(rows[i], a, f.decision_at));
}

function actionRow(send) {
  const tr = document.createElement("tr");
  tr.innerHTML = "<td><span class=name></span> <span class=muted "
    + "title='the pattern the robot prefers on this leg'></span></td>"
    + "<td></td><td></td><td></td><td></td><td><button>go</button></td>";
  const go = tr.querySelector("button");
  go.onclick = () => send({ type: "action", via: go.dataset.action });
  return tr;
}

function fillActionRow(tr, a, from) {
  const c = tr.cells;
  tr.classList.toggle("greedy", a.greedy);
  setText(c[0].firstChild, a.action);
  setText(c[0].lastChild, a.pattern || "");
  setText(c[1], a.q.toFixed(2));
  setText(c[2], a.bias.toFixed(0));
  setText(c[3], a.r_user_raw === a.r_user ? a.r_user.toFixed(2)
    : `${a.r_user_raw.toFixed(2)} → ${a.r_user.toFixed(2)}`);
  setText(c[4], `[${a.lower.toFixed(1)}, ${a.upper === null ? "∞" : a.upper.toFixed(1)}]`);
  const go = c[5].firstChild;
  go.dataset.action = a.action;
  go.title = `From ${from}, run the controller to ${a.action}`;
}

// ---------------------------------------------------------------- zone checkboxes
// One <label> per zone, made once per map. A box follows the server only when the server's
// state changes (`data-server`), so a click stays checked until its toggle is done (or is
// refused: then `resyncZones`); `busy` (a zone job runs) disables every box meanwhile.
export function updateZones(box, zones, busy, send) {
  if (box.dataset.zones !== zones.map((z) => z.name).join("\n")) {
    box.dataset.zones = zones.map((z) => z.name).join("\n");
    box.replaceChildren(...(zones.length ? zones.map((z) => zoneLabel(z.name, send))
      : [document.createTextNode("none on this map")]));
  }
  zones.forEach((z, i) => {
    const label = box.children[i], input = label.firstChild;
    input.disabled = busy;
    if (input.dataset.server !== String(z.active)) {
      input.dataset.server = String(z.active);
      input.checked = z.active;
    }
    label.classList.toggle("zone-on", z.active);
  });
}

export function resyncZones(box) {
  for (const input of box.querySelectorAll("input[data-zone]")) {
    input.checked = input.dataset.server === "true";
  }
}

function zoneLabel(name, send) {
  const label = document.createElement("label");
  const input = document.createElement("input");
  input.type = "checkbox";
  input.dataset.zone = name;
  input.title = `Forbid zone ${name} (or allow it again)`;
  input.onchange = () => send({ type: "zone", name, active: input.checked });
  label.append(input, ` ${name}`);
  return label;
}

// ---------------------------------------------------------------- event log
// Newest first; only events not shown yet are added (by their sequence number), so it
// works whether a frame carries the recent log or only the events new to this tab.
export function updateEvents(list, events, keep = 200) {
  const shown = Number(list.dataset.seq || 0);
  const fresh = events.filter((e) => e.seq > shown);
  if (!fresh.length) return;
  for (const e of fresh) {
    const said = esc(e.text) + (e.reason ? ` <b>[${esc(e.reason)}]</b>` : "");
    const last = list.firstElementChild;
    if (last && last.dataset.said === said) { // the same again (a held key): count it
      const n = Number(last.dataset.times || 1) + 1;
      last.dataset.times = String(n);
      last.querySelector(".t").textContent = e.t.toFixed(1);
      last.querySelector(".times").textContent = `×${n}`;
      continue;
    }
    const li = document.createElement("li");
    li.className = e.kind;
    li.dataset.said = said;
    li.innerHTML = `<span class="t">${e.t.toFixed(1)}</span>${said}<span class="times"></span>`;
    list.prepend(li);
  }
  while (list.children.length > keep) list.lastChild.remove();
  list.dataset.seq = String(fresh[fresh.length - 1].seq);
}

export function resetEvents(list) { list.replaceChildren(); list.dataset.seq = "0"; }
