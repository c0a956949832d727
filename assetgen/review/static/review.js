// The review page's list and marks: a classic script, so it runs from file:// too (the 3D player, a module, needs
// `assetgen review BAKE_DIR --serve`). It owns the lines, the sort and filters, the selection and the marks; the
// player listens for "review:select" and reads window.reviewApp.
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("review-data").textContent);
  const served = location.protocol === "http:" || location.protocol === "https:";
  const storageKey = `assetgen-review:${data.bake}`;
  const $ = (id) => document.getElementById(id);
  const byId = new Map(data.lines.map((line) => [line.id, line]));
  const state = { marks: { ...data.marks }, sort: { key: "rank", up: true }, selected: null, unsaved: false,
                  shown: [], position: new Map(), rendered: 0, gap: null };

  if (!served) {  // marks made from file:// live in this browser until saved as review.json
    try {
      const kept = JSON.parse(localStorage.getItem(storageKey) || "null");
      if (kept && kept.marks) { Object.assign(state.marks, kept.marks); state.unsaved = !!kept.unsaved; }
    } catch (error) { /* storage may be off for file:// */ }
  }

  const fmt = (x, digits) => (x === null || x === undefined ? "–" : Number(x).toFixed(digits));
  const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
  const stale = (line, mark) => !!mark && mark.hash !== line.hash;
  const markOf = (line) => state.marks[line.id] || null;

  // -- the table ---------------------------------------------------------------------------------------------
  function sortValue(line, key) {
    const mark = markOf(line);
    switch (key) {
      case "warnings": return line.warnings.length + (line.error ? 100 : 0);
      case "relaxed": return line.relaxed.length;
      case "confidence": return line.confidence === null ? 2 : line.confidence;
      case "duration": return line.duration === null ? -1 : line.duration;
      case "mark": return mark ? (stale(line, mark) ? 0 : mark.status === "flagged" ? 1 : 2) : 3;
      case "speaker": return line.speaker || "";
      default: return line[key];
    }
  }

  function visible() {
    const query = $("search").value.trim().toLowerCase();
    const speaker = $("speaker").value;
    const markFilter = $("mark-filter").value;
    const lines = data.lines.filter((line) => {
      const mark = markOf(line);
      if (speaker && line.speaker !== speaker) return false;
      if ($("only-warnings").checked && !line.warnings.length && !line.error) return false;
      if ($("only-relaxed").checked && !line.relaxed.length) return false;
      if ($("only-low").checked && !line.low_confidence) return false;
      if (markFilter === "none" && mark) return false;
      if (markFilter === "stale" && !stale(line, mark)) return false;
      if ((markFilter === "flagged" || markFilter === "approved") && (!mark || mark.status !== markFilter)) return false;
      if (query) {
        const hay = [line.id, line.speaker, line.text, line.error, ...line.warnings, ...line.relaxed, mark && mark.note]
          .filter(Boolean).join("\n").toLowerCase();
        if (!hay.includes(query)) return false;
      }
      return true;
    });
    const { key, up } = state.sort;
    lines.sort((a, b) => {
      const va = sortValue(a, key), vb = sortValue(b, key);
      const order = typeof va === "string" ? va.localeCompare(vb) : va - vb;
      return (up ? order : -order) || a.rank - b.rank;
    });
    return lines;
  }

  // A long bake's table grows as it is scrolled: the first PAGE rows, then PAGE more whenever the end comes near,
  // so that sorting, filtering and stepping through lines stay quick (10,000 rows at once took seconds to lay out).
  // A line stepped to far below them is shown in a window of rows of its own, after a spacer row that stands for
  // the rows between (``state.gap``: {from, to} of the listed lines, and its row); they fill in, PAGE at a time, as
  // the spacer is scrolled into view or stepped into.
  const PAGE = 200;

  function row(line) {
    const mark = markOf(line);
    const markCell = mark ? `<span class="badge ${esc(mark.status)}">${esc(mark.status)}</span>` +
      (stale(line, mark) ? '<span class="badge stale" title="the line was re-baked since it was marked">stale</span>' : "") +
      (mark.note ? ` <span class="small">${esc(mark.note)}</span>` : "") : "";
    const warnings = line.error ? `failed: ${esc(line.error)}` : line.warnings.map(esc).join("<br>");
    const confidence = line.confidence === null ? "–" : fmt(line.confidence, 2);
    return `<tr data-id="${esc(line.id)}"${line.id === state.selected ? ' class="selected"' : ""}>` +
      `<td class="num">${line.rank}</td><td>${esc(line.id)}</td><td>${esc(line.speaker || "–")}</td>` +
      `<td class="text">${esc(line.text)}</td><td class="num">${fmt(line.duration, 2)}</td>` +
      `<td class="num${line.low_confidence ? " low" : ""}">${confidence}</td>` +
      `<td class="relaxed${line.relaxed.length ? " warn" : ""}">${line.relaxed.map(esc).join("<br>")}</td>` +
      `<td class="warnings ${line.error ? "failed" : line.warnings.length ? "warn" : ""}">${warnings}</td><td>${markCell}</td></tr>`;
  }

  function renderTable(keep = false) {
    const lines = visible();
    const shown = keep ? (state.gap ? state.gap.from : state.rendered) : 0;
    state.shown = lines;  // what the table lists, in its order: the arrow keys step through it
    state.position = new Map(lines.map((line, i) => [line.id, i]));
    state.rendered = 0;
    state.gap = null;
    document.querySelector("#lines tbody").innerHTML = "";
    // a new sort or filter lists from the top (the selected line keeps its place, its row comes when stepped to);
    // ``keep``: as many rows as before, and the selected line's, so a mark does not move the view
    renderRows(Math.max(PAGE, shown));
    if (keep) reveal(state.position.get(state.selected));
    $("shown").textContent = `${lines.length} of ${data.lines.length} lines`;
    for (const th of document.querySelectorAll("#lines th")) {
      th.classList.toggle("sorted", th.dataset.key === state.sort.key);
      th.classList.toggle("up", th.dataset.key === state.sort.key && !state.sort.up);
    }
    renderCounts();
    return lines;
  }

  function renderRows(count) {  // the table's rows up to ``count`` of the listed lines
    const end = Math.min(state.shown.length, count);
    if (end > state.rendered) {
      document.querySelector("#lines tbody").insertAdjacentHTML("beforeend", state.shown.slice(state.rendered, end).map(row).join(""));
      state.rendered = end;
    }
    const left = state.shown.length - state.rendered;
    $("more").hidden = !left;
    $("more").textContent = `${left} more ${left === 1 ? "line" : "lines"} below`;
  }

  const spacer = (count) => `<tr class="gap"><td colspan="9" style="height: ${count * state.rowHeight}px">` +
    `${count} ${count === 1 ? "line" : "lines"} here, listed as they come into view</td></tr>`;

  function reveal(at) {  // the row of listed line ``at`` in the table (none for undefined)
    if (at === undefined) return;
    const gap = state.gap;
    if (gap && at >= gap.from && at < gap.to) return fillGap(at - gap.from < gap.to - at ? "top" : "bottom", at);
    if (at < state.rendered) return;
    if (at < state.rendered + 2 * PAGE) return renderRows(at + 1);
    // far below: the rows after the first block go, and the line's window follows a spacer
    const body = document.querySelector("#lines tbody");
    const keepTop = gap ? gap.from : state.rendered;
    if (gap) nearGap.unobserve(gap.row);
    while (body.children.length > keepTop) body.lastElementChild.remove();
    state.rowHeight = state.rowHeight || (body.children.length ? body.offsetHeight / body.children.length : 24);
    const from = at - Math.floor(PAGE / 2);
    body.insertAdjacentHTML("beforeend", spacer(from - keepTop));
    state.gap = { from: keepTop, to: from, row: body.lastElementChild };
    state.rendered = from;
    renderRows(at + Math.floor(PAGE / 2));
    nearGap.observe(state.gap.row);
  }

  function fillGap(side, at) {  // PAGE more rows of the gap (or as far as ``at``), at its top or its bottom
    const gap = state.gap;
    if (side === "top") {
      const end = Math.min(gap.to, Math.max(gap.from + PAGE, (at ?? 0) + 1));
      gap.row.insertAdjacentHTML("beforebegin", state.shown.slice(gap.from, end).map(row).join(""));
      gap.from = end;
    } else {
      const start = Math.max(gap.from, Math.min(gap.to - PAGE, at ?? gap.to));
      gap.row.insertAdjacentHTML("afterend", state.shown.slice(start, gap.to).map(row).join(""));
      gap.to = start;
    }
    nearGap.unobserve(gap.row);
    if (gap.from >= gap.to) {
      gap.row.remove();
      state.gap = null;
      return;
    }
    gap.row.outerHTML = spacer(gap.to - gap.from);
    gap.row = document.querySelector("#lines tbody tr.gap");
    nearGap.observe(gap.row);  // observed afresh: it reports again while the spacer is still in reach
  }

  function renderCounts() {
    const marks = data.lines.map(markOf);
    const n = (status) => marks.filter((m) => m && m.status === status).length;
    const stales = data.lines.filter((line) => stale(line, markOf(line))).length;
    $("counts").textContent = `${data.lines.length} lines · ${n("flagged")} flagged · ${n("approved")} approved · ` +
      `${marks.filter((m) => !m).length} unmarked` + (stales ? ` · ${stales} stale` : "");
  }

  // -- the selected line -------------------------------------------------------------------------------------
  const rowOf = (id) => document.querySelector(`#lines tbody tr[data-id="${CSS.escape(id)}"]`);

  function select(id) {
    const line = byId.get(id);
    if (!line) return;
    if (state.selected !== null) rowOf(state.selected)?.classList.remove("selected");
    state.selected = id;
    reveal(state.position.get(id));
    rowOf(id)?.classList.add("selected");
    rowOf(id)?.scrollIntoView({ block: "nearest" });
    $("line-title").textContent = `${line.id}` + (line.speaker ? ` · ${line.speaker}` : "") +
      (line.duration !== null ? ` · ${fmt(line.duration, 2)} s` : "");
    $("line-text").textContent = line.text;
    const facts = [];
    if (line.error) facts.push(`<div class="bad">failed: ${esc(line.error)}</div>`);
    if (line.confidence !== null) {
      facts.push(`<div>alignment confidence <span class="${line.low_confidence ? "low" : ""}">${fmt(line.confidence, 3)}</span>` +
        (line.low_confidence ? " (low)" : "") + "</div>");
      if (line.sentences.length) {
        facts.push("<ul>" + line.sentences.map((s, i) => `<li class="sentence${s.low_confidence ? " bad" : ""}" data-sentence="${i}" ` +
          `title="play from here">${fmt(s.start, 2)}–${fmt(s.end, 2)} s · ${fmt(s.confidence, 3)} · ${esc(s.text)}</li>`).join("") + "</ul>");
      }
    }
    if (line.relaxed.length) facts.push(`<div class="warn">relaxed: ${line.relaxed.map(esc).join("; ")}</div>`);
    for (const warning of line.warnings) facts.push(`<div class="warn">warning: ${esc(warning)}</div>`);
    if (!facts.length && !line.error) facts.push("<div>no warnings; every constraint met as asked</div>");
    $("line-facts").innerHTML = facts.join("");
    renderMark();
    window.dispatchEvent(new CustomEvent("review:select", { detail: line }));
  }

  function move(step) {
    const lines = state.shown;
    const at = state.position.get(state.selected) ?? -1;
    const next = lines[Math.min(lines.length - 1, Math.max(0, at + step))];
    if (next) select(next.id);
  }

  // -- marks -------------------------------------------------------------------------------------------------
  function renderMark() {
    const line = byId.get(state.selected);
    const mark = line && markOf(line);
    for (const id of ["approve", "flag", "clear"]) $(id).disabled = !line || line.status !== "baked";
    $("approve").classList.toggle("on", !!mark && mark.status === "approved");
    $("flag").classList.toggle("on", !!mark && mark.status === "flagged");
    $("note").value = mark ? mark.note : "";
    $("mark-state").textContent = !mark ? "not marked" :
      `${mark.status}${mark.time ? " " + mark.time : ""}` + (stale(line, mark) ? " — stale: the line was re-baked since it was marked" : "");
  }

  async function setMark(status) {
    const line = byId.get(state.selected);
    if (!line) return;
    const note = $("note").value;
    if (served) {
      try {
        const response = await fetch("../review.json", {
          method: "POST", headers: { "Content-Type": "application/json" },
          body: JSON.stringify({ id: line.id, status, note }),
        });
        const answer = await response.json();
        if (!response.ok) throw new Error(answer.error || response.statusText);
        state.marks = answer.marks;
        saveState(`saved to review.json (${line.id} ${status || "cleared"})`);
      } catch (error) {
        saveState(`not saved: ${error.message}`, "error");
        return;
      }
    } else {
      if (status) {
        state.marks[line.id] = { status, note, hash: line.hash, time: new Date().toISOString().replace(/\.\d+Z$/, "Z") };
      } else {
        delete state.marks[line.id];
      }
      state.unsaved = true;
      keepLocally();
    }
    const order = state.sort.key === "mark" || $("mark-filter").value;
    if (order) {
      renderTable(true);  // the mark moves the line in the list or out of it
    } else {  // the line's row alone changes
      const before = rowOf(line.id);
      if (before) { before.insertAdjacentHTML("afterend", row(line)); before.remove(); }
      renderCounts();
    }
    renderMark();
  }

  function keepLocally() {
    try { localStorage.setItem(storageKey, JSON.stringify({ marks: state.marks, unsaved: state.unsaved })); } catch (error) { /* off */ }
    if (state.unsaved) saveState("marks not saved yet: Save review.json… and put it in the bake folder", "unsaved");
    $("save-file").hidden = served;
  }

  function saveState(text, kind) {
    $("save-state").textContent = text;
    $("save-state").className = kind || "";
  }

  async function saveFile() {  // without a server: the File System Access API where there is one, else a download
    const text = JSON.stringify({ schema_version: 1, marks: state.marks }, null, 1) + "\n";
    try {
      if (window.showSaveFilePicker) {
        const handle = await window.showSaveFilePicker({ suggestedName: "review.json",
          types: [{ description: "review marks", accept: { "application/json": [".json"] } }] });
        const writable = await handle.createWritable();
        await writable.write(text);
        await writable.close();
      } else {
        const link = document.createElement("a");
        link.href = URL.createObjectURL(new Blob([text], { type: "application/json" }));
        link.download = "review.json";
        link.click();
        setTimeout(() => URL.revokeObjectURL(link.href), 1000);
      }
      state.unsaved = false;
      keepLocally();
      saveState("review.json written: it belongs in the bake folder, beside manifest.json");
    } catch (error) {
      if (error.name !== "AbortError") saveState(`not saved: ${error.message}`, "error");
    }
  }

  // -- wiring ------------------------------------------------------------------------------------------------
  $("bake-name").textContent = data.bake;
  if (data.notes.length) { $("notes").hidden = false; $("notes").textContent = data.notes.join("\n"); }
  const speakers = [...new Set(data.lines.map((line) => line.speaker).filter(Boolean))].sort();
  $("speaker").insertAdjacentHTML("beforeend", speakers.map((s) => `<option>${esc(s)}</option>`).join(""));
  for (const id of ["search", "speaker", "mark-filter", "only-warnings", "only-relaxed", "only-low"]) {
    $(id).addEventListener("input", () => renderTable());
  }
  for (const th of document.querySelectorAll("#lines th")) {
    th.addEventListener("click", () => {
      const key = th.dataset.key;
      state.sort = { key, up: state.sort.key === key ? !state.sort.up : key !== "warnings" && key !== "relaxed" };
      renderTable();
    });
  }
  const nearEnd = new IntersectionObserver((seen) => {
    if (!seen.some((e) => e.isIntersecting)) return;
    renderRows(state.rendered + PAGE);
    nearEnd.unobserve($("more"));  // observed afresh, it reports again if the end is still near (a tall window)
    nearEnd.observe($("more"));
  }, { rootMargin: "800px" });
  nearEnd.observe($("more"));
  const nearGap = new IntersectionObserver((seen) => {  // the spacer in reach: its rows fill in from the side in view
    const entry = seen.find((e) => e.isIntersecting && state.gap && e.target === state.gap.row);
    if (entry) fillGap(entry.boundingClientRect.top >= 0 ? "top" : "bottom");
  }, { rootMargin: "800px" });
  document.querySelector("#lines tbody").addEventListener("click", (event) => {
    const row = event.target.closest("tr");
    if (row) select(row.dataset.id);
  });
  $("approve").addEventListener("click", () => setMark("approved"));
  $("flag").addEventListener("click", () => setMark("flagged"));
  $("clear").addEventListener("click", () => setMark(null));
  $("save-file").addEventListener("click", saveFile);
  $("note").addEventListener("change", () => {  // an edited note is saved with the line's mark
    const line = byId.get(state.selected);
    const mark = line && markOf(line);
    if (mark && $("note").value !== mark.note) setMark(mark.status);
  });
  $("line-facts").addEventListener("click", (event) => {
    const item = event.target.closest("[data-sentence]");
    const line = byId.get(state.selected);
    if (item && line) window.dispatchEvent(new CustomEvent("review:seek", { detail: line.sentences[item.dataset.sentence].start + line.audio_start }));
  });
  document.addEventListener("click", (event) => {  // a clicked button lets go of the focus: space plays, not clicks it again
    const button = event.target.closest("button");
    if (button) button.blur();
  });
  document.addEventListener("keydown", (event) => {
    if (event.target.closest("input, textarea, select") || event.ctrlKey || event.metaKey || event.altKey) return;
    const keys = { ArrowDown: () => move(1), ArrowUp: () => move(-1), a: () => setMark("approved"),
                   f: () => { setMark("flagged"); $("note").focus(); } };
    if (keys[event.key]) { event.preventDefault(); keys[event.key](); }
  });

  window.reviewApp = { data, state, served, select, selected: () => byId.get(state.selected) || null, setMark };

  if (served) {  // the player is a module: browsers load those over HTTP only, so from file:// it is not asked for
    const script = document.createElement("script");
    script.type = "module";
    script.src = "static/player.js";
    document.body.append(script);
  }
  if (served) {  // the marks as the server has them now (the page embeds those of when it was written)
    fetch("../review.json", { cache: "no-store" }).then((r) => (r.ok ? r.json() : null)).then((document) => {
      if (document && document.marks) { state.marks = document.marks; renderTable(true); renderMark(); }
    }).catch(() => {});
    saveState("marks save to review.json as you make them");
  } else {
    $("player-message").hidden = false;  // browsers do not run module scripts from file://
    $("player-message").textContent = "The 3D player and the curves need the page served: run assetgen review BAKE_DIR --serve " +
      "and open the address it prints. From this file you can still sort, filter and mark lines.";
    keepLocally();
    if (!state.unsaved) saveState("opened from a file: marks stay in this browser until you save review.json");
  }
  const first = renderTable()[0];
  if (first) select(first.id);
})();
