// A local API reference rendered from /openapi.json: every operation with its parameters, body and responses.

function el(tag, props = {}, ...children) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

function typeOf(schema, spec) {
  if (!schema) return "";
  if (schema.$ref) return schema.$ref.split("/").pop();
  if (schema.anyOf) return schema.anyOf.map((s) => typeOf(s, spec)).join(" | ");
  if (schema.enum) return schema.enum.map((v) => JSON.stringify(v)).join(" | ");
  if (schema.type === "array") return `${typeOf(schema.items, spec)}[]`;
  const bounds = [];
  if (schema.minimum !== undefined) bounds.push(`>= ${schema.minimum}`);
  if (schema.exclusiveMinimum !== undefined) bounds.push(`> ${schema.exclusiveMinimum}`);
  if (schema.maximum !== undefined) bounds.push(`<= ${schema.maximum}`);
  if (schema.maxLength !== undefined) bounds.push(`length <= ${schema.maxLength}`);
  return `${schema.type || "any"}${bounds.length ? ` (${bounds.join(", ")})` : ""}`;
}

function operation(path, method, op, spec) {
  const box = el("section", { className: "op" });
  box.append(el("h3", {}, el("span", { className: `method ${method}`, textContent: method.toUpperCase() }), path));
  if (op.summary) box.append(el("p", { textContent: op.summary }));
  if (op.description && op.description !== op.summary) box.append(el("p", { className: "muted", textContent: op.description }));
  const params = op.parameters || [];
  if (params.length) {
    const table = el("table", {}, el("tr", {}, ...["parameter", "in", "type", "description"].map((h) => el("th", { textContent: h }))));
    for (const p of params) {
      table.append(el("tr", {}, el("td", {}, el("code", { textContent: p.name + (p.required ? " *" : "") })),
        el("td", { textContent: p.in }), el("td", { textContent: typeOf(p.schema, spec) }),
        el("td", { textContent: p.description || p.schema?.description || "" })));
    }
    box.append(table);
  }
  if (op.requestBody) {
    const types = Object.entries(op.requestBody.content || {}).map(([t, c]) => `${t}: ${typeOf(c.schema, spec)}`);
    box.append(el("p", {}, el("strong", { textContent: "body " }), types.join("; ")));
  }
  const ok = [];
  const errors = [];
  for (const [code, r] of Object.entries(op.responses || {})) {
    const content = r.content || {};
    const [type, body] = Object.entries(content)[0] || [];
    if (code.startsWith("2")) ok.push(`${code} ${type || ""}${body?.schema ? ` → ${typeOf(body.schema, spec)}` : ""}`);
    else errors.push(code);
  }
  box.append(el("p", { className: "muted", textContent: `returns ${ok.join(", ")}; refusals ${errors.join(", ")} → ErrorOut` }));
  return box;
}

async function main() {
  const spec = await (await fetch("/openapi.json")).json();
  const root = document.getElementById("docs");
  root.replaceChildren(el("p", { textContent: spec.info.description || "" }));
  for (const [path, item] of Object.entries(spec.paths)) {
    for (const [method, op] of Object.entries(item)) root.append(operation(path, method, op, spec));
  }
  root.append(el("h2", { textContent: "Schemas" }));
  for (const [name, schema] of Object.entries(spec.components?.schemas || {})) {
    const details = el("details", { className: "op" }, el("summary", {}, el("code", { textContent: name })));
    details.append(el("pre", { textContent: JSON.stringify(schema, null, 1) }));
    root.append(details);
  }
}

main().catch((err) => { document.getElementById("docs").textContent = `Could not load the API description: ${err}`; });
