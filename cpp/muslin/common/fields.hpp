#pragma once
#include <type_traits>

/// Settings and statistics structs are declared from one X-macro list per struct, each entry
/// X(type, name, default, doc), so declaring a field, its default, its doc and the table that
/// bindings and accumulators walk is one line:
///
///     #define MUSLIN_FOO_FIELDS(X) X(double, rate, 0.1, "what it is, with units")
///     struct Foo { MUSLIN_FIELDS(Foo, MUSLIN_FOO_FIELDS) };
///
/// Foo::for_each_field(visit) calls visit(name, &Foo::member, doc) for every field, in the
/// order listed.  Defaults with commas must be parenthesised (Vec3(0.0, 0.0, -9.81)).
#define MUSLIN_FIELD_TABLE(Struct, LIST, DECLARE, VISIT) \
    LIST(DECLARE)                                        \
    template <class Visit>                               \
    static void for_each_field(Visit&& visit) {          \
        using Self = Struct;                             \
        LIST(VISIT)                                      \
    }
#define MUSLIN_DECLARE_FIELD(type, name, init, doc) type name = init;
#define MUSLIN_VISIT_FIELD(type, name, init, doc) visit(#name, &Self::name, doc);
#define MUSLIN_FIELDS(Struct, LIST) MUSLIN_FIELD_TABLE(Struct, LIST, MUSLIN_DECLARE_FIELD, MUSLIN_VISIT_FIELD)

namespace muslin {

/// How a statistic adds up over steps (accumulate_stats): summed, and-ed, or per step only.
enum class Combine { sum, all, last };

}  // namespace muslin

/// Statistics lists have one more column, X(type, name, init, combine, doc), combine naming a
/// muslin::Combine; for_each_field then calls visit(name, &Struct::member, combine, doc).
#define MUSLIN_DECLARE_STAT(type, name, init, combine, doc) type name = init;
#define MUSLIN_VISIT_STAT(type, name, init, combine, doc) visit(#name, &Self::name, ::muslin::Combine::combine, doc);
#define MUSLIN_STATS(Struct, LIST) MUSLIN_FIELD_TABLE(Struct, LIST, MUSLIN_DECLARE_STAT, MUSLIN_VISIT_STAT)

namespace muslin {

/// Adds one step's statistics to running totals, each field as its list says.
template <class Stats>
void accumulate_stats(Stats& total, const Stats& step) {
    Stats::for_each_field([&](const char*, auto member, Combine how, const char*) {
        using T = std::remove_reference_t<decltype(total.*member)>;
        if constexpr (std::is_same_v<T, bool>) {
            if (how == Combine::all) total.*member = total.*member && step.*member;
        } else {
            if (how == Combine::sum) total.*member += step.*member;
        }
    });
}

}  // namespace muslin
